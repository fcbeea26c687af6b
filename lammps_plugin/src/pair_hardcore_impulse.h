/* -*- c++ -*- ----------------------------------------------------------
   Fragmentation styles for LAMMPS: pair_style hardcore/impulse.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#ifndef FRAGMENT_PAIR_HARDCORE_IMPULSE_H
#define FRAGMENT_PAIR_HARDCORE_IMPULSE_H

#include "pair.h"

namespace LAMMPS_NS {

class FixHardcoreImpulse;

class PairHardcoreImpulse : public Pair {
  friend class FixHardcoreImpulse;

 public:
  PairHardcoreImpulse(class LAMMPS *);
  ~PairHardcoreImpulse() override;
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

  // keyword defaults
  static constexpr int DEFAULT_MAXSWEEPS = 100;
  static constexpr double DEFAULT_MAXOVERLAP = 0.5;

  // ID of the internal fix that resolves the collisions of every step
  static const char *const FIX_ID;

 protected:
  int maxsweeps;               // rounds of collisions resolved per step
  double maxoverlap;           // overlap at the start of a step that stops the run, / d
  double contact_skin_user;    // keyword value; < 0: automatic
  double contact_skin;         // in use (set by init_style)
  double **d, **eta;           // contact distance and restitution per type pair

  // entries of pvector (compute pair hardcore/impulse), on energy steps
  enum { APPROACHING = 0, APPROACH_ENERGY = 1, IN_CONTACT = 2, MAX_PAIR_ENERGY = 3, NEXTRA = 4 };

  FixHardcoreImpulse *fix_collide;

  void allocate();
  void ensure_fix();
  void approach_diagnostics();
  bool bond_rest_lengths_known() const;
  void check_written_coeffs();
};

}    // namespace LAMMPS_NS

#endif
