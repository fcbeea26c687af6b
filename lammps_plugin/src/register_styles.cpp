/* ----------------------------------------------------------------------
   Fragmentation styles for LAMMPS: registration in a LAMMPS instance.
   Debian's LAMMPS (29 Sep 2021) has no plugin command, so the styles are
   inserted into the creator maps of Force and Modify directly. A LAMMPS
   with the PLUGIN package loads them with `plugin load` (plugin.cpp).
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#include "register_styles.h"

#include "bond_harmonic_break.h"
#include "fix_harmonic_break.h"
#include "fix_hardcore_impulse.h"
#include "fix_nve_subcycle.h"
#include "force.h"
#include "lammps.h"
#include "modify.h"
#include "pair_hardcore_impulse.h"
#include "pair_hardcore_inelastic.h"

using namespace LAMMPS_NS;

const char *const fragment::BOND_STYLE = "harmonic/break";
const char *const fragment::PAIR_STYLE = "hardcore/inelastic";
const char *const fragment::FIX_STYLE = "HARMONIC/BREAK";
const char *const fragment::IMPULSE_PAIR_STYLE = "hardcore/impulse";
const char *const fragment::IMPULSE_FIX_STYLE = "HARDCORE/IMPULSE";
const char *const fragment::SUBCYCLE_FIX_STYLE = "nve/subcycle";

Bond *fragment::create_bond(LAMMPS *lmp)
{
  return new BondHarmonicBreak(lmp);
}

Pair *fragment::create_pair(LAMMPS *lmp)
{
  return new PairHardcoreInelastic(lmp);
}

Fix *fragment::create_fix(LAMMPS *lmp, int narg, char **arg)
{
  return new FixHarmonicBreak(lmp, narg, arg);
}

Pair *fragment::create_impulse_pair(LAMMPS *lmp)
{
  return new PairHardcoreImpulse(lmp);
}

Fix *fragment::create_impulse_fix(LAMMPS *lmp, int narg, char **arg)
{
  return new FixHardcoreImpulse(lmp, narg, arg);
}

Fix *fragment::create_subcycle_fix(LAMMPS *lmp, int narg, char **arg)
{
  return new FixNVESubcycle(lmp, narg, arg);
}

extern "C" int fragment_register_styles(void *handle)
{
  if (!handle) return 1;
  auto lmp = static_cast<LAMMPS *>(handle);
  (*lmp->force->bond_map)[fragment::BOND_STYLE] = &fragment::create_bond;
  (*lmp->force->pair_map)[fragment::PAIR_STYLE] = &fragment::create_pair;
  (*lmp->modify->fix_map)[fragment::FIX_STYLE] = &fragment::create_fix;
  (*lmp->force->pair_map)[fragment::IMPULSE_PAIR_STYLE] = &fragment::create_impulse_pair;
  (*lmp->modify->fix_map)[fragment::IMPULSE_FIX_STYLE] = &fragment::create_impulse_fix;
  (*lmp->modify->fix_map)[fragment::SUBCYCLE_FIX_STYLE] = &fragment::create_subcycle_fix;
  return 0;
}

extern "C" const char *fragment_styles_version()
{
  return "0.1.0";
}
