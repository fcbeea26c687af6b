/* -*- c++ -*- ----------------------------------------------------------
   Fragmentation styles for LAMMPS: number formatting for messages. The
   fmt-based overloads of LAMMPS's error functions do not link against
   Debian's library (see compat/fmt/format.h), so messages are built as
   plain strings.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#ifndef FRAGMENT_FORMAT_H
#define FRAGMENT_FORMAT_H

#include <cstdio>
#include <string>

namespace LAMMPS_NS {
namespace fragment {

// `value` with `digits` significant digits, as %g does
inline std::string num(double value, int digits = 6)
{
  char buf[40];
  snprintf(buf, sizeof(buf), "%.*g", digits, value);
  return buf;
}

}    // namespace fragment
}    // namespace LAMMPS_NS

#endif
