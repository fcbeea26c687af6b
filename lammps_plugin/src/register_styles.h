/* -*- c++ -*- ----------------------------------------------------------
   Fragmentation styles for LAMMPS: registration in a LAMMPS instance.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#ifndef FRAGMENT_REGISTER_STYLES_H
#define FRAGMENT_REGISTER_STYLES_H

extern "C" {
// Insert bond_style harmonic/break, pair_style hardcore/inelastic and their
// internal fix into the style maps of the LAMMPS instance `handle` (a
// LAMMPS_NS::LAMMPS *, as returned by lammps_open() or held by the Python
// module's lammps().lmp). Returns 0 on success, 1 for a null handle.
int fragment_register_styles(void *handle);

// Version string of these styles.
const char *fragment_styles_version();
}

#endif
