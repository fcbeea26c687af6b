/* -*- c++ -*- ----------------------------------------------------------
   Fragmentation styles for LAMMPS: pair_style hardcore/inelastic.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#ifndef FRAGMENT_PAIR_HARDCORE_INELASTIC_H
#define FRAGMENT_PAIR_HARDCORE_INELASTIC_H

#include "pair_hardcore_base.h"

#include <vector>

namespace LAMMPS_NS {

class PairHardcoreInelastic : public PairHardcoreBase {
 public:
  PairHardcoreInelastic(class LAMMPS *);
  ~PairHardcoreInelastic() override;
  void compute(int, int) override;
  void settings(int, char **) override;
  void init_style() override;
  double init_one(int, int) override;
  void write_restart_settings(FILE *) override;
  void read_restart_settings(FILE *) override;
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

  // fix nve/subcycle integrates the contacts itself in substeps of each
  // step (found at init_style, before the damping is calibrated for the
  // substep); 1 without it, and then compute() applies the forces
  int get_substeps() const { return substeps; }
  // the distance beyond d of the contact list (0: none), set by init_style
  double get_contact_skin() const { return contact_skin; }
  // the contact's force over r (fpair, as in compute()) on a pair at
  // separation del (xi - xj, rsq = |del|^2 < cutsq) with velocities vi, vj;
  // its elastic energy in `energy`; stops the run beyond maxoverlap
  double contact_fpair(int i, int j, double rsq, const double *del, const double *vi,
                       const double *vj, double &energy);

 protected:
  double vmax;           // approach speed the core is sized for (velocity units)
  double overlap;        // overlap allowed at vmax, fraction of d
  double **zeta;         // damping ratio giving restitution eta
  double **omega;        // contact angular frequency vmax / (overlap d)

  // contact list: the pairs of LAMMPS's list closer than d + contact_skin,
  // rebuilt when LAMMPS rebuilds or an atom has moved contact_skin / 2, so
  // that a large neighbour skin does not put bonded neighbours at rest into
  // every step's loop
  int substeps;          // of fix nve/subcycle; 1 without it
  class FixNVESubcycle *subcycle_fix;    // applies the contact forces, if any

  std::vector<int> contact_first, contact_j;
  std::vector<int> contact_atoms;    // ilist positions that have candidates
  std::vector<double> x_at_build;    // local positions when it was built
  bigint contact_ncalls;             // neighbor->ncalls when it was built

  void allocate() override;
  void update_contact_list();
  int candidate_atoms() const;
  int candidates(int n, const int *&jlist, int &jnum) const;
  void approach_diagnostics();
  void subcycled_energies();
  void overlap_error(int i, int j, double ratio);
};

}    // namespace LAMMPS_NS

#endif
