/* ----------------------------------------------------------------------
   Fragmentation styles for LAMMPS: internal fix HARMONIC/BREAK.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#include "fix_harmonic_break.h"

#include "atom.h"
#include "bond_harmonic_break.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "neighbor.h"

#include <string>

#include <cstring>

using namespace LAMMPS_NS;
using namespace FixConst;

/* ---------------------------------------------------------------------- */

FixHarmonicBreak::FixHarmonicBreak(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), forward_count(nullptr), forward_fresh(nullptr), reverse_values(nullptr)
{
  if (narg != 3) error->all(FLERR, std::string("Illegal fix HARMONIC/BREAK command: takes no arguments"));
  vector_flag = 1;
  size_vector = 2;
  global_freq = 1;
  extvector = 0;
  comm_forward = 2;
  comm_reverse = 1;
}

/* ---------------------------------------------------------------------- */

int FixHarmonicBreak::setmask()
{
  return 0;
}

/* ----------------------------------------------------------------------
   both elements of a bond up to its breakup length must be known to the
   rank that computes it: the ghost cut-off must reach that far
------------------------------------------------------------------------- */

void FixHarmonicBreak::setup(int /*vflag*/)
{
  auto bond = dynamic_cast<BondHarmonicBreak *>(force->bond);
  if (!bond) return;
  const bool ghosts = comm->nprocs > 1 || domain->xperiodic || domain->yperiodic ||
      domain->zperiodic;
  const double cutghost = neighbor->cutneighmax > comm->cutghostuser ? neighbor->cutneighmax
                                                                      : comm->cutghostuser;
  // a bond is tested for breaking one step after its partner was last
  // placed in the ghost shell: allow a skin's travel beyond lbar
  const double need = bond->max_breakup_length() + neighbor->skin;
  if (ghosts && cutghost < need) {
    char buf[256];
    snprintf(buf, sizeof(buf),
             "bond_style harmonic/break: the ghost cut-off %g is shorter than the longest "
             "breakup length plus the neighbour skin, %g; use 'comm_modify cutoff %g' or more",
             cutghost, need, need);
    error->all(FLERR, std::string(buf));
  }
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
  int m = 0;
  for (int i = 0; i < n; i++) {
    buf[m++] = forward_count[list[i]];
    buf[m++] = forward_fresh[list[i]];
  }
  return m;
}

/* ---------------------------------------------------------------------- */

void FixHarmonicBreak::unpack_forward_comm(int n, int first, double *buf)
{
  int m = 0;
  for (int i = first; i < first + n; i++) {
    forward_count[i] = static_cast<int>(buf[m++]);
    forward_fresh[i] = static_cast<int>(buf[m++]);
  }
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
