/* -*- c++ -*- ----------------------------------------------------------
   Fragmentation styles for LAMMPS: pair_style hardcore/impulse.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#ifndef FRAGMENT_PAIR_HARDCORE_IMPULSE_H
#define FRAGMENT_PAIR_HARDCORE_IMPULSE_H

#include "pair_hardcore_base.h"

namespace LAMMPS_NS {

class FixHardcoreImpulse;

class PairHardcoreImpulse : public PairHardcoreBase {
  friend class FixHardcoreImpulse;

 public:
  PairHardcoreImpulse(class LAMMPS *);
  void compute(int, int) override;
  void settings(int, char **) override;
  void init_style() override;
  double init_one(int, int) override;
  void write_restart_settings(FILE *) override;
  void read_restart_settings(FILE *) override;
  double single(int, int, int, int, double, double, double, double &) override;
  double memory_usage() override;

  // keyword defaults
  static constexpr int DEFAULT_MAXSWEEPS = 100;
  static constexpr double DEFAULT_MAXOVERLAP = 0.5;

  // ID of the internal fix that resolves the collisions of every step
  static const char *const FIX_ID;

 protected:
  int maxsweeps;               // rounds of collisions resolved per step

  FixHardcoreImpulse *fix_collide;

  void ensure_fix();
  void coeffs_set() override { ensure_fix(); }
  void approach_diagnostics();
};

}    // namespace LAMMPS_NS

#endif
