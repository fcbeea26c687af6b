/* -*- c++ -*- ----------------------------------------------------------
   Fragmentation styles for LAMMPS: bond_style harmonic/break.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#ifndef FRAGMENT_BOND_HARMONIC_BREAK_H
#define FRAGMENT_BOND_HARMONIC_BREAK_H

#include "bond.h"

#include <cstdio>
#include <string>
#include <vector>

namespace LAMMPS_NS {

class FixHarmonicBreak;

class BondHarmonicBreak : public Bond {
 public:
  BondHarmonicBreak(class LAMMPS *);
  ~BondHarmonicBreak() override;
  void compute(int, int) override;
  void settings(int, char **) override;
  void coeff(int, char **) override;
  void init() override;
  void init_style() override;
  double equilibrium_distance(int) override;
  void write_restart(FILE *) override;
  void read_restart(FILE *) override;
  void write_data(FILE *) override;
  double single(int, double, int, int, double &) override;
  void *extract(const char *, int &) override;
  double memory_usage() override;

  bigint bonds_broken() const { return nbroken_total; }
  double max_breakup_length() const;

  // ID and property name of the per-atom count of broken bonds
  static const char *const COUNT_FIX_ID;
  static const char *const COUNT_NAME;
  static const char *const FRESH_NAME;
  // ID of the internal fix that communicates counts and reports totals
  static const char *const STATE_FIX_ID;

 protected:
  double *k, *r0, *rbreak, *tau, *weaken;    // per bond type
  double *damp_rate;                         // 2/tau, 0 when tau = 0
  double *damp_coeff;                        // 2 m_red/tau if uniform_mass, else 2/tau
  double **weaken_power;                     // weaken^n, n = 0..MAXPOWER
  int damping_any, weakening_any;
  int weakening_live;    // some count is non-zero: weakening changes lbar
  int uniform_mass;      // all elements have the same mass

  // the record of this instance's settings (file PATH, append), handed to
  // the internal fix, which owns the record, once it exists
  std::string record_path;
  bool record_append;
  bool record_pending;

  FixHarmonicBreak *fix_state;
  int count_index;      // index of the count vector in atom->ivector
  int fresh_index;      // index of the vector of breaks at step fresh_step
  int *count;           // per-atom broken-bond count (owned + ghost)
  int *fresh;           // the part of count that broke at step fresh_step
  bigint fresh_step;    // last step with breaks
  double restart_time;  // simulated time and step of the restart file read,
  bigint restart_step;  //   if any (-1: none), see simulation_time()

  std::vector<double> breaks;     // this step's breaks recorded here, RECORD_SIZE each
  std::vector<int> break_atoms;   // their two local atom indices
  bigint nbroken_total;

  void allocate();
  template <int EVFLAG> void dispatch(int damp, int weaken_now);
  template <int EVFLAG, int DAMP, int WEAKEN> void eval();
  double breakup_length(int type, int n) const;
  void break_bond(int n, int i1, int i2, double r);
  void remove_from_atom(int i, tagint partner);
  double simulation_time() const;
  void finish_breaks();
  void ensure_state_fix();
  FixHarmonicBreak *find_state_fix() const;
  void find_count_vectors();
  void check_not_hybrid();
  std::string unset_types() const;
  void check_written_coeffs(const char *command);
};

}    // namespace LAMMPS_NS

#endif
