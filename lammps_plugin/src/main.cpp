/* ----------------------------------------------------------------------
   Fragmentation styles for LAMMPS: the `lmp` driver. It is LAMMPS's own
   main program with the project's styles registered before the input is
   read, so it takes the same command-line options and runs under mpirun.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#include "input.h"
#include "lammps.h"
#include "register_styles.h"

#include <mpi.h>

#ifdef __linux__
#include <csignal>
#include <sys/prctl.h>
#include <unistd.h>
#endif

#include <cstring>
#include <string>
#include <vector>

using namespace LAMMPS_NS;

namespace {
// -restart2data / -restart2dump read a restart file inside LAMMPS's
// constructor, before the styles could be registered: the driver takes
// them out of the command line and runs the same two commands afterwards.
struct Conversion {
  std::string read;     // read_restart command
  std::string write;    // write_data or write_dump command
};

bool is_switch(const char *arg)
{
  return arg[0] == '-' && arg[1] != '\0';
}

std::vector<char *> take_conversion(int argc, char **argv, Conversion &conversion)
{
  std::vector<char *> kept;
  for (int i = 0; i < argc; i++) {
    const bool to_data = !strcmp(argv[i], "-restart2data") || !strcmp(argv[i], "-r2data");
    const bool to_dump = !strcmp(argv[i], "-restart2dump") || !strcmp(argv[i], "-r2dump");
    if (!to_data && !to_dump) {
      kept.push_back(argv[i]);
      continue;
    }
    std::vector<std::string> values;
    while (i + 1 < argc && !is_switch(argv[i + 1])) values.push_back(argv[++i]);
    if (values.size() < (to_data ? 2u : 4u)) {
      kept.push_back(argv[i]);    // let LAMMPS report the bad switch
      continue;
    }
    // as in LAMMPS, the keyword remap belongs to read_restart
    conversion.read = "read_restart " + values[0];
    conversion.write = to_data ? "write_data" : "write_dump";
    for (std::size_t v = 1; v < values.size(); v++) {
      if (values[v] == "remap") conversion.read += " remap";
      else conversion.write += " " + values[v];
    }
  }
  kept.push_back(nullptr);
  return kept;
}
}    // namespace

int main(int argc, char **argv)
{
#ifdef __linux__
  // a rank never outlives the mpirun (or shell) that started it: if that
  // dies, even by SIGKILL, the kernel sends this process SIGTERM
  const pid_t parent = getppid();
  prctl(PR_SET_PDEATHSIG, SIGTERM);
  if (getppid() != parent) return 1;
#endif
  MPI_Init(&argc, &argv);
  MPI_Comm world = MPI_COMM_WORLD;

  Conversion conversion;
  std::vector<char *> args = take_conversion(argc, argv, conversion);

  auto lmp = new LAMMPS(static_cast<int>(args.size()) - 1, args.data(), world);
  fragment_register_styles(lmp);
  if (conversion.read.empty()) {
    lmp->input->file();
  } else {
    lmp->input->one(conversion.read);
    lmp->input->one(conversion.write);
  }
  delete lmp;

  MPI_Barrier(world);
  MPI_Finalize();
  return 0;
}
