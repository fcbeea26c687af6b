/* -*- c++ -*- ----------------------------------------------------------
   Fragmentation styles for LAMMPS: registration in a LAMMPS instance.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#ifndef FRAGMENT_REGISTER_STYLES_H
#define FRAGMENT_REGISTER_STYLES_H

extern "C" {
// Insert bond_style harmonic/break, pair_style hardcore/inelastic, pair_style
// hardcore/impulse, their internal fixes and fix nve/subcycle into the style maps of the
// LAMMPS instance `handle` (a LAMMPS_NS::LAMMPS *, as returned by
// lammps_open() or held by the Python module's lammps().lmp). Returns 0 on
// success, 1 for a null handle.
int fragment_register_styles(void *handle);

// Version string of these styles.
const char *fragment_styles_version();
}

namespace LAMMPS_NS {
class LAMMPS;
class Bond;
class Pair;
class Fix;

namespace fragment {
// The styles' names and creators, shared by fragment_register_styles() and
// the plugin entry point (plugin.cpp).
extern const char *const BOND_STYLE;    // harmonic/break
extern const char *const PAIR_STYLE;    // hardcore/inelastic
extern const char *const FIX_STYLE;     // HARMONIC/BREAK, created by the bond style
extern const char *const IMPULSE_PAIR_STYLE;    // hardcore/impulse
extern const char *const IMPULSE_FIX_STYLE;     // HARDCORE/IMPULSE, created by that pair style
extern const char *const SUBCYCLE_FIX_STYLE;    // nve/subcycle
Bond *create_bond(LAMMPS *lmp);
Pair *create_pair(LAMMPS *lmp);
Fix *create_fix(LAMMPS *lmp, int narg, char **arg);
Pair *create_impulse_pair(LAMMPS *lmp);
Fix *create_impulse_fix(LAMMPS *lmp, int narg, char **arg);
Fix *create_subcycle_fix(LAMMPS *lmp, int narg, char **arg);
}    // namespace fragment
}    // namespace LAMMPS_NS

#endif
