/* -*- c++ -*- ----------------------------------------------------------
   Fragmentation styles for LAMMPS: every pair of atoms closer than a
   cut-off, from a sparse cell list whose cost follows the atoms, not the
   box. LAMMPS's binned lists span the whole shrink-wrapped box, which
   grows to metres as fragments fly apart, and its bins then cost more
   than everything else; here cells of the cut-off's size are sorted by
   key and looked up in a hash table. Used by fix HARDCORE/IMPULSE and fix
   nve/subcycle for their candidate pairs.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#ifndef FRAGMENT_SPARSE_PAIRS_H
#define FRAGMENT_SPARSE_PAIRS_H

#include <cstdint>
#include <utility>
#include <vector>

namespace LAMMPS_NS {
namespace fragment {

class SparsePairs {
 public:
  // the pairs of atoms 0..nall-1 (positions x[a][0..2]) closer than cut
  // with at least one local atom (index < nlocal), the local one first
  // (the smaller index if both are), appended to pair_i / pair_j (cleared
  // first); in an order fixed by the positions' cells and the indices
  void find(double **x, int nlocal, int nall, double cut, std::vector<int> &pair_i,
            std::vector<int> &pair_j);
  double memory_usage() const;

 private:
  std::vector<std::pair<std::uint64_t, int>> keyed;
  std::vector<std::uint64_t> cell_key;
  std::vector<int> cell_start, table;
};

// each atom's pairs, both ways (CSR): the pairs `which` (indices into
// pair_i / pair_j, in their order; every pair if null) that atom a
// belongs to are rows[first[a] .. first[a + 1]); `fill` is scratch
void pairs_by_atom(int nall, const std::vector<int> &pair_i, const std::vector<int> &pair_j,
                   const std::vector<int> *which, std::vector<int> &first, std::vector<int> &rows,
                   std::vector<int> &fill);

}    // namespace fragment
}    // namespace LAMMPS_NS

#endif
