/* ----------------------------------------------------------------------
   Fragmentation styles for LAMMPS: registration in a LAMMPS instance.
   Debian's LAMMPS (29 Sep 2021) has no plugin command, so the styles are
   inserted into the creator maps of Force and Modify directly.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#include "register_styles.h"

#include "bond_harmonic_break.h"
#include "fix_harmonic_break.h"
#include "force.h"
#include "lammps.h"
#include "modify.h"
#include "pair_hardcore_inelastic.h"

using namespace LAMMPS_NS;

namespace {
Bond *create_bond_harmonic_break(LAMMPS *lmp)
{
  return new BondHarmonicBreak(lmp);
}

Pair *create_pair_hardcore_inelastic(LAMMPS *lmp)
{
  return new PairHardcoreInelastic(lmp);
}

Fix *create_fix_harmonic_break(LAMMPS *lmp, int narg, char **arg)
{
  return new FixHarmonicBreak(lmp, narg, arg);
}
}    // namespace

extern "C" int fragment_register_styles(void *handle)
{
  if (!handle) return 1;
  auto lmp = static_cast<LAMMPS *>(handle);
  (*lmp->force->bond_map)["harmonic/break"] = &create_bond_harmonic_break;
  (*lmp->force->pair_map)["hardcore/inelastic"] = &create_pair_hardcore_inelastic;
  (*lmp->modify->fix_map)["HARMONIC/BREAK"] = &create_fix_harmonic_break;
  return 0;
}

extern "C" const char *fragment_styles_version()
{
  return "0.1.0";
}
