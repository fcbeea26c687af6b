/* -*- c++ -*- ----------------------------------------------------------
   Fragmentation styles for LAMMPS: the differences between the LAMMPS
   versions the same sources are built against, Debian 12's 29 Sep 2021
   (build/lmp, build/libfragment_styles.so) and current releases with the
   PLUGIN package (fragment_styles_plugin.so). Every version check of the
   styles is here.

   LAMMPS_VERSION_NUMBER (yyyymmdd of the LAMMPS release whose headers are
   compiled against) is defined by lammps_plugin/CMakeLists.txt: installed
   LAMMPS headers carry no version.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#ifndef FRAGMENT_LAMMPS_COMPAT_H
#define FRAGMENT_LAMMPS_COMPAT_H

#include "comm.h"

#ifndef LAMMPS_VERSION_NUMBER
#error "LAMMPS_VERSION_NUMBER (yyyymmdd of the LAMMPS headers) is set by lammps_plugin/CMakeLists.txt"
#endif

namespace LAMMPS_NS {
namespace fragment {

// Forward (owned to ghost) and reverse (ghost to owner) communication of a
// fix's per-atom values, `size` per atom. LAMMPS 24 Mar 2022 renamed
// Comm::forward_comm_fix / reverse_comm_fix to overloads of forward_comm /
// reverse_comm.
inline void forward_comm(Comm *comm, Fix *fix, int size)
{
#if LAMMPS_VERSION_NUMBER >= 20220324
  comm->forward_comm(fix, size);
#else
  comm->forward_comm_fix(fix, size);
#endif
}

inline void reverse_comm(Comm *comm, Fix *fix, int size)
{
#if LAMMPS_VERSION_NUMBER >= 20220324
  comm->reverse_comm(fix, size);
#else
  comm->reverse_comm_fix(fix, size);
#endif
}

}    // namespace fragment
}    // namespace LAMMPS_NS

#endif
