/* -*- c++ -*- ----------------------------------------------------------
   Fragmentation styles for LAMMPS: pair_style hardcore/inelastic.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#ifndef FRAGMENT_PAIR_HARDCORE_INELASTIC_H
#define FRAGMENT_PAIR_HARDCORE_INELASTIC_H

#include "pair.h"

#include <vector>

namespace LAMMPS_NS {

class PairHardcoreInelastic : public Pair {
 public:
  PairHardcoreInelastic(class LAMMPS *);
  ~PairHardcoreInelastic() override;
  void compute(int, int) override;
  void settings(int, char **) override;
  void coeff(int, char **) override;
  void init_style() override;
  double init_one(int, int) override;
  void write_restart(FILE *) override;
  void read_restart(FILE *) override;
  void write_restart_settings(FILE *) override;
  void read_restart_settings(FILE *) override;
  void write_data(FILE *) override;
  void write_data_all(FILE *) override;
  double single(int, int, int, int, double, double, double, double &) override;
  void *extract(const char *, int &) override;
  double memory_usage() override;

  // omega0 * dt above these is an error / a warning
  static constexpr double OMEGA_DT_STABLE = 0.5;
  static constexpr double OMEGA_DT_ACCURATE = 0.3;
  // keyword defaults; overlap is the workflow's measured default
  // (contact_overlap, docs/benchmarks.md "accuracy")
  static constexpr double DEFAULT_VMAX = 2.0e4;
  static constexpr double DEFAULT_OVERLAP = 0.025;
  static constexpr double DEFAULT_MAXOVERLAP = 0.5;

 protected:
  double vmax;           // approach speed the core is sized for (velocity units)
  double overlap;        // overlap allowed at vmax, fraction of d
  double maxoverlap;     // overlap that stops the run, fraction of d
  double **d, **eta;     // contact distance and restitution per type pair
  double **zeta;         // damping ratio giving restitution eta
  double **omega;        // contact angular frequency vmax / (overlap d)

  // contact list: the pairs of LAMMPS's list closer than d + contact_skin,
  // rebuilt when LAMMPS rebuilds or an atom has moved contact_skin / 2, so
  // that a large neighbour skin does not put bonded neighbours at rest into
  // every step's loop
  double contact_skin_user;    // keyword value; < 0: automatic
  double contact_skin;         // in use; 0: loop over LAMMPS's list
  std::vector<int> contact_first, contact_j;
  std::vector<int> contact_atoms;    // ilist positions that have candidates
  std::vector<double> x_at_build;    // local positions when it was built
  bigint contact_ncalls;             // neighbor->ncalls when it was built

  // entries of pvector (compute pair hardcore/inelastic), on energy steps
  enum { APPROACHING = 0, APPROACH_ENERGY = 1, IN_CONTACT = 2, MAX_PAIR_ENERGY = 3, NEXTRA = 4 };

  void allocate();
  void update_contact_list();
  int candidate_atoms() const;
  int candidates(int n, const int *&jlist, int &jnum) const;
  void approach_diagnostics();
  void overlap_error(int i, int j, double ratio);
  bool bond_rest_lengths_known() const;
  void check_written_coeffs();
};

}    // namespace LAMMPS_NS

#endif
