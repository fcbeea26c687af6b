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

using namespace LAMMPS_NS;

int main(int argc, char **argv)
{
  MPI_Init(&argc, &argv);
  MPI_Comm world = MPI_COMM_WORLD;

  auto lmp = new LAMMPS(argc, argv, world);
  fragment_register_styles(lmp);
  lmp->input->file();
  delete lmp;

  MPI_Barrier(world);
  MPI_Finalize();
  return 0;
}
