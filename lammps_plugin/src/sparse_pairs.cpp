/* ----------------------------------------------------------------------
   Fragmentation styles for LAMMPS: pairs closer than a cut-off from a
   sparse cell list (sparse_pairs.h).
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#include "sparse_pairs.h"

#include <algorithm>
#include <cmath>

using namespace LAMMPS_NS::fragment;

void SparsePairs::find(double **x, int nlocal, int nall, double cut, std::vector<int> &pair_i,
                       std::vector<int> &pair_j)
{
  pair_i.clear();
  pair_j.clear();
  const double cutsq = cut * cut;
  if (nall > 0 && cut > 0.0) {
    // cell coordinates from the lowest corner, 21 bits each
    double lo[3] = {x[0][0], x[0][1], x[0][2]};
    for (int a = 1; a < nall; a++)
      for (int k = 0; k < 3; k++) lo[k] = std::min(lo[k], x[a][k]);
    const double inv = 1.0 / cut;
    constexpr std::uint64_t MASK = (1u << 21) - 1;
    keyed.resize(nall);
    for (int a = 0; a < nall; a++) {
      std::uint64_t key = 0;
      for (int k = 0; k < 3; k++) {
        const double c = std::floor((x[a][k] - lo[k]) * inv);
        // beyond 2^21 cells (an extent of 2e6 contact distances) cells wrap:
        // far atoms then share cells, which costs time but misses no pair
        key = (key << 21) | (static_cast<std::uint64_t>(c) & MASK);
      }
      keyed[a] = {key, a};
    }
    std::sort(keyed.begin(), keyed.end());
    // the occupied cells, and a hash table from cell key to cell
    cell_start.clear();
    cell_key.clear();
    for (int k = 0; k < nall; k++)
      if (k == 0 || keyed[k].first != keyed[k - 1].first) {
        cell_start.push_back(k);
        cell_key.push_back(keyed[k].first);
      }
    const int ncells = static_cast<int>(cell_key.size());
    cell_start.push_back(nall);
    int bits = 4;
    while ((std::size_t(1) << bits) < 2 * static_cast<std::size_t>(ncells)) bits++;
    const std::size_t size = std::size_t(1) << bits;
    table.assign(size, -1);
    // Fibonacci hashing: the top bits of the product mix all of the key's
    auto slot = [bits](std::uint64_t key) {
      return static_cast<std::size_t>((key * 0x9E3779B97F4A7C15ull) >> (64 - bits));
    };
    for (int c = 0; c < ncells; c++) {
      std::size_t h = slot(cell_key[c]);
      while (table[h] >= 0) h = (h + 1) & (size - 1);
      table[h] = c;
    }
    auto find = [&](std::uint64_t key) {
      std::size_t h = slot(key);
      while (table[h] >= 0) {
        if (cell_key[table[h]] == key) return table[h];
        h = (h + 1) & (size - 1);
      }
      return -1;
    };
    // each cell against itself and the 13 neighbours ahead of it
    for (int c = 0; c < ncells; c++) {
      const std::uint64_t key = cell_key[c];
      const std::int64_t cx = (key >> 42) & MASK, cy = (key >> 21) & MASK, cz = key & MASK;
      for (int off = 13; off < 27; off++) {
        const int dx = off / 9 - 1, dy = (off / 3) % 3 - 1, dz = off % 3 - 1;
        const std::uint64_t nkey = (static_cast<std::uint64_t>((cx + dx) & MASK) << 42) |
            (static_cast<std::uint64_t>((cy + dy) & MASK) << 21) |
            static_cast<std::uint64_t>((cz + dz) & MASK);
        const int n = (off == 13) ? c : find(nkey);
        if (n < 0) continue;
        for (int ka = cell_start[c]; ka < cell_start[c + 1]; ka++) {
          const int ia = keyed[ka].second;
          const double xa = x[ia][0], ya = x[ia][1], za = x[ia][2];
          const int kb0 = (n == c) ? ka + 1 : cell_start[n];
          for (int kb = kb0; kb < cell_start[n + 1]; kb++) {
            const int ib = keyed[kb].second;
            if (ia >= nlocal && ib >= nlocal) continue;
            const double dx2 = xa - x[ib][0], dy2 = ya - x[ib][1], dz2 = za - x[ib][2];
            if (dx2 * dx2 + dy2 * dy2 + dz2 * dz2 >= cutsq) continue;
            // the local atom first
            const bool a_first = ia < nlocal && (ib >= nlocal || ia < ib);
            pair_i.push_back(a_first ? ia : ib);
            pair_j.push_back(a_first ? ib : ia);
          }
        }
      }
    }
  }
}

void LAMMPS_NS::fragment::pairs_by_atom(int nall, const std::vector<int> &pair_i,
                                         const std::vector<int> &pair_j, const std::vector<int> *which,
                                         std::vector<int> &first, std::vector<int> &rows,
                                         std::vector<int> &fill)
{
  const int n = which ? static_cast<int>(which->size()) : static_cast<int>(pair_i.size());
  auto pair_at = [which](int k) { return which ? (*which)[k] : k; };
  first.assign(nall + 1, 0);
  for (int k = 0; k < n; k++) {
    const int p = pair_at(k);
    first[pair_i[p] + 1]++;
    first[pair_j[p] + 1]++;
  }
  for (int a = 0; a < nall; a++) first[a + 1] += first[a];
  rows.resize(2 * static_cast<std::size_t>(n));
  fill.assign(first.begin(), first.end() - 1);
  for (int k = 0; k < n; k++) {
    const int p = pair_at(k);
    rows[fill[pair_i[p]]++] = p;
    rows[fill[pair_j[p]]++] = p;
  }
}

double SparsePairs::memory_usage() const
{
  return static_cast<double>(cell_start.capacity() + table.capacity()) * sizeof(int) +
      static_cast<double>(keyed.capacity()) * sizeof(std::pair<std::uint64_t, int>) +
      static_cast<double>(cell_key.capacity()) * sizeof(std::uint64_t);
}
