/* ----------------------------------------------------------------------
   Fragmentation styles for LAMMPS: internal fix HARMONIC/BREAK.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#include "fix_harmonic_break.h"

#include "atom.h"
#include "bond_harmonic_break.h"
#include "error.h"
#include "force.h"

#include <cstring>

using namespace LAMMPS_NS;
using namespace FixConst;

/* ---------------------------------------------------------------------- */

FixHarmonicBreak::FixHarmonicBreak(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), forward_values(nullptr), reverse_values(nullptr)
{
  if (narg != 3) error->all(FLERR, std::string("Illegal fix HARMONIC/BREAK command: takes no arguments"));
  vector_flag = 1;
  size_vector = 2;
  global_freq = 1;
  extvector = 0;
  comm_forward = 1;
  comm_reverse = 1;
}

/* ---------------------------------------------------------------------- */

int FixHarmonicBreak::setmask()
{
  return 0;
}

/* ----------------------------------------------------------------------
   [0] bonds broken so far, [1] surviving bonds
------------------------------------------------------------------------- */

double FixHarmonicBreak::compute_vector(int n)
{
  auto bond = dynamic_cast<BondHarmonicBreak *>(force->bond);
  if (!bond) error->all(FLERR, std::string("Fix HARMONIC/BREAK needs bond_style harmonic/break"));
  if (n == 0) return (double) bond->bonds_broken();
  return (double) atom->nbonds;
}

/* ---------------------------------------------------------------------- */

int FixHarmonicBreak::pack_forward_comm(int n, int *list, double *buf, int /*pbc_flag*/,
                                        int * /*pbc*/)
{
  for (int i = 0; i < n; i++) buf[i] = forward_values[list[i]];
  return n;
}

/* ---------------------------------------------------------------------- */

void FixHarmonicBreak::unpack_forward_comm(int n, int first, double *buf)
{
  for (int i = 0; i < n; i++) forward_values[first + i] = static_cast<int>(buf[i]);
}

/* ---------------------------------------------------------------------- */

int FixHarmonicBreak::pack_reverse_comm(int n, int first, double *buf)
{
  for (int i = 0; i < n; i++) buf[i] = reverse_values[first + i];
  return n;
}

/* ---------------------------------------------------------------------- */

void FixHarmonicBreak::unpack_reverse_comm(int n, int *list, double *buf)
{
  for (int i = 0; i < n; i++) reverse_values[list[i]] += static_cast<int>(buf[i]);
}
