/* ----------------------------------------------------------------------
   Fragmentation styles for LAMMPS: the entry point of
   fragment_styles_plugin.so, for `plugin load` in a LAMMPS built with the
   PLUGIN package. The loader opens the library, looks up
   lammpsplugin_init() and calls it with the LAMMPS instance, the library's
   handle and a registration function, which takes one record per style.

   A plugin is compiled against one LAMMPS's headers and uses its classes
   directly, so it is refused by a LAMMPS of another release, another MPI
   (the size of MPI_Comm) or other integer sizes, with an error rather than
   a crash.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#include "register_styles.h"

#include "error.h"
#include "lammps.h"
#include "library.h"

#include <mpi.h>

#include <string>

#ifndef LAMMPS_VERSION_NUMBER
#error "LAMMPS_VERSION_NUMBER is set by lammps_plugin/CMakeLists.txt"
#endif
#ifndef FRAGMENT_LAMMPS_VERSION
#error "FRAGMENT_LAMMPS_VERSION (as LAMMPS prints it, e.g. \"22 Jul 2025\") is set by CMakeLists.txt"
#endif

using namespace LAMMPS_NS;

// The record the PLUGIN package reads for every style, declared here with
// the same layout because installed LAMMPS trees do not ship its header:
// the LAMMPS version the style was built for (LAMMPS prints a note when it
// differs from its own), the kind of style ("bond", "pair", "fix", ...), its
// name, two descriptive strings, its creator and the handle of the library,
// by which LAMMPS counts the styles that still need it. LAMMPS keeps a copy
// of the record, so the strings must live as long as the library.
extern "C" {
typedef void *(fragment_create1)(void *);                  // bond, pair: (LAMMPS *)
typedef void *(fragment_create2)(void *, int, char **);    // fix: (LAMMPS *, narg, arg)
struct fragment_plugin_record {
  const char *version;
  const char *style;
  const char *name;
  const char *info;
  const char *author;
  union {
    fragment_create1 *v1;
    fragment_create2 *v2;
  } creator;
  void *handle;
};
typedef void (*fragment_plugin_register)(fragment_plugin_record *, void *);

void lammpsplugin_init(void *lmp, void *handle, void *regfunc);
}

namespace {
const char *const AUTHOR = "lattice-fragments project";

std::string num(long value)
{
  return std::to_string(value);
}

// this library and the LAMMPS loading it agree on the MPI library, the
// integer sizes and the release; otherwise an error on all ranks
void check_host(LAMMPS *lmp)
{
  // a LAMMPS without MPI (its STUBS library) reports 0
  const int host_comm = lammps_config_has_mpi_support();
  if (host_comm != 0 && host_comm != static_cast<int>(sizeof(MPI_Comm)))
    lmp->error->all(FLERR,
                    "fragment_styles_plugin.so was compiled with an mpi.h whose MPI_Comm has " +
                        num(sizeof(MPI_Comm)) + " bytes, this LAMMPS's has " + num(host_comm) +
                        ": build the plugin with the mpi.h of the MPI library this LAMMPS is "
                        "linked to (MPICH's for the PyPI lammps wheel)");
  const char *names[] = {"bigint", "tagint", "imageint"};
  const int sizes[] = {static_cast<int>(sizeof(bigint)), static_cast<int>(sizeof(tagint)),
                       static_cast<int>(sizeof(imageint))};
  for (int k = 0; k < 3; k++) {
    const int host = lammps_extract_setting(lmp, names[k]);
    if (host != sizes[k])
      lmp->error->all(FLERR,
                      std::string("fragment_styles_plugin.so was compiled with a ") + names[k] +
                          " of " + num(sizes[k]) + " bytes, this LAMMPS has " + num(host) +
                          ": build it with this LAMMPS's integer sizes (LAMMPS_SMALLBIG, "
                          "LAMMPS_BIGBIG or LAMMPS_SMALLSMALL)");
  }
  if (lmp->num_ver != LAMMPS_VERSION_NUMBER)
    lmp->error->all(FLERR, std::string("fragment_styles_plugin.so was compiled against the "
                                       "headers of LAMMPS ") +
                               FRAGMENT_LAMMPS_VERSION + " and cannot be loaded into LAMMPS " +
                               lmp->version + ": build it against this LAMMPS's headers");
}
}    // namespace

extern "C" void lammpsplugin_init(void *lmp, void *handle, void *regfunc)
{
  auto instance = static_cast<LAMMPS *>(lmp);
  check_host(instance);
  auto add = reinterpret_cast<fragment_plugin_register>(regfunc);

  fragment_plugin_record record{};
  record.version = FRAGMENT_LAMMPS_VERSION;
  record.author = AUTHOR;
  record.handle = handle;

  record.style = "bond";
  record.name = fragment::BOND_STYLE;
  record.info = "harmonic bond that breaks at a breakup length, with dashpot and weakening";
  record.creator.v1 = reinterpret_cast<fragment_create1 *>(&fragment::create_bond);
  add(&record, lmp);

  record.style = "pair";
  record.name = fragment::PAIR_STYLE;
  record.info = "inelastic hard-core contact (spring-dashpot with restitution eta)";
  record.creator.v1 = reinterpret_cast<fragment_create1 *>(&fragment::create_pair);
  add(&record, lmp);

  // internal: created by bond_style harmonic/break, not by input decks
  record.style = "fix";
  record.name = fragment::FIX_STYLE;
  record.info = "internal state and break record of bond_style harmonic/break";
  record.creator.v2 = reinterpret_cast<fragment_create2 *>(&fragment::create_fix);
  add(&record, lmp);

  record.style = "pair";
  record.name = fragment::IMPULSE_PAIR_STYLE;
  record.info = "perfectly hard inelastic cores, collisions resolved as impulses (restitution eta)";
  record.creator.v1 = reinterpret_cast<fragment_create1 *>(&fragment::create_impulse_pair);
  add(&record, lmp);

  // internal: created by pair_style hardcore/impulse
  record.style = "fix";
  record.name = fragment::IMPULSE_FIX_STYLE;
  record.info = "collisions of pair_style hardcore/impulse, between the drift and the forces";
  record.creator.v2 = reinterpret_cast<fragment_create2 *>(&fragment::create_impulse_fix);
  add(&record, lmp);

  record.style = "fix";
  record.name = fragment::SUBCYCLE_FIX_STYLE;
  record.info = "velocity Verlet with the contacts of hardcore/inelastic in substeps";
  record.creator.v2 = reinterpret_cast<fragment_create2 *>(&fragment::create_subcycle_fix);
  add(&record, lmp);
}
