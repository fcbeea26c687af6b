/* -*- c++ -*- ----------------------------------------------------------
   Fragmentation styles for LAMMPS: internal fix HARMONIC/BREAK, created by
   bond_style harmonic/break. It carries the per-atom broken-bond counts
   across MPI ranks, reports the bond totals as a global vector and owns
   the break record: the bond style hands it each step's breaks, the fix
   gathers and writes them at thermo output steps (fix_modify flush N:
   every N steps), before restart files and at the end of every run.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#ifndef FRAGMENT_FIX_HARMONIC_BREAK_H
#define FRAGMENT_FIX_HARMONIC_BREAK_H

#include "fix.h"
#include "lmptype.h"

#include <cstdio>
#include <string>
#include <vector>

namespace LAMMPS_NS {

class FixHarmonicBreak : public Fix {
 public:
  FixHarmonicBreak(class LAMMPS *, int, char **);
  ~FixHarmonicBreak() override;
  int setmask() override;
  void init() override;
  void setup(int) override;
  void min_setup(int) override;
  void end_of_step() override;
  void post_run() override;
  void write_restart_file(const char *) override;
  int modify_param(int, char **) override;
  double compute_vector(int) override;
  double memory_usage() override;

  int pack_forward_comm(int, int *, double *, int, int *) override;
  void unpack_forward_comm(int, int, double *) override;
  int pack_reverse_comm(int, int, double *) override;
  void unpack_reverse_comm(int, int *, double *) override;

  // one break: step, time, id1, id2, midpoint x, y, z, length
  enum { RECORD_SIZE = 8 };
  // flush interval with 'thermo 0' (thermo output only at a run's ends)
  enum { FLUSH_EVERY_NO_THERMO = 1000 };

  // the break record; all ranks call these with the same arguments
  bool recording() const { return !record_path.empty(); }
  // a record is written, or was written before the restart file just read
  bool record_wanted() const { return recording() || record_expected; }
  void set_record(const std::string &path, bool append);    // "": none
  void expect_record(bool expected) { record_expected = expected; }
  // the breaks of one call of the bond style, RECORD_SIZE values each
  void add_breaks(const std::vector<double> &breaks);
  void flush();

  // what the bond style tells its fix: the bonds broken so far (the fix's
  // vector) and the longest breakup length (the ghost cut-off checked at set-up)
  void set_bond_state(bigint broken, double longest_breakup);
  void set_bonds_broken(bigint broken) { broken_total = broken; }    // after a step's breaks
  // one int per atom (owned + ghost), zeroed: this step's break counts
  int *zeroed_counts(int nall);
  // the ghosts' values of ``per_atom`` added onto their owners
  void sum_onto_owners(int *per_atom);
  // two per-atom arrays of the owners copied to their ghosts
  void copy_to_ghosts(int *first, int *second);

 private:
  // the arrays the communication in progress reads and writes
  int *forward_first, *forward_second;    // forward: two values per atom
  int *reverse_values;                    // reverse: one value per atom
  int *counts;                            // zeroed_counts(), nmax_counts long
  int nmax_counts;
  bigint broken_total;
  double longest_breakup;

  std::string record_path;    // empty: no record
  FILE *record_fp;            // rank 0
  bool record_expected;       // read_restart of a run with a record, no file given yet
  int flush_every;            // 0: at every thermo output step
  double ncalls;              // calls of the bond style with breaks so far
  // this rank's breaks since the last flush: the call number, then
  // RECORD_SIZE values, per break
  std::vector<double> pending;

  bool bond_style_active() const;
  void open_record(bool append);
  void close_record();
  void write_record(std::vector<double> &all);
};

}    // namespace LAMMPS_NS

#endif
