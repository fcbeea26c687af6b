/* -*- c++ -*- ----------------------------------------------------------
   Fragmentation styles for LAMMPS: internal fix HARMONIC/BREAK, created by
   bond_style harmonic/break. It carries the per-atom broken-bond counts
   across MPI ranks and reports the bond totals as a global vector.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#ifndef FRAGMENT_FIX_HARMONIC_BREAK_H
#define FRAGMENT_FIX_HARMONIC_BREAK_H

#include "fix.h"

namespace LAMMPS_NS {

class FixHarmonicBreak : public Fix {
 public:
  FixHarmonicBreak(class LAMMPS *, int, char **);
  int setmask() override;
  void setup(int) override;
  double compute_vector(int) override;

  int pack_forward_comm(int, int *, double *, int, int *) override;
  void unpack_forward_comm(int, int, double *) override;
  int pack_reverse_comm(int, int, double *) override;
  void unpack_reverse_comm(int, int *, double *) override;

  // arrays the next communication reads and writes; set by the bond style
  int *forward_count, *forward_fresh;    // forward: two values per atom
  int *reverse_values;                   // reverse: one value per atom
};

}    // namespace LAMMPS_NS

#endif
