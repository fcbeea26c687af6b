/* ----------------------------------------------------------------------
   Fragmentation styles for LAMMPS: what the two hard-core pair styles
   share (pair_hardcore_base.h).
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#include "pair_hardcore_base.h"

#include "atom.h"
#include "bond.h"
#include "comm.h"
#include "error.h"
#include "force.h"
#include "fragment_format.h"
#include "memory.h"
#include "utils.h"

#include <cmath>
#include <cstring>

using namespace LAMMPS_NS;
using fragment::num;

/* ---------------------------------------------------------------------- */

PairHardcoreBase::PairHardcoreBase(LAMMPS *lmp, const char *style_name) :
    Pair(lmp), style(style_name), d(nullptr), eta(nullptr), maxoverlap(0.5),
    contact_skin_user(-1.0), contact_skin(0.0)
{
  writedata = 1;
  single_enable = 1;
  nextra = NEXTRA;
  pvector = new double[nextra];
  for (int m = 0; m < nextra; m++) pvector[m] = 0.0;
}

/* ---------------------------------------------------------------------- */

PairHardcoreBase::~PairHardcoreBase()
{
  delete[] pvector;
  if (allocated) {
    memory->destroy(setflag);
    memory->destroy(cutsq);
    memory->destroy(d);
    memory->destroy(eta);
  }
}

/* ---------------------------------------------------------------------- */

void PairHardcoreBase::allocate()
{
  allocated = 1;
  const int np1 = atom->ntypes + 1;
  memory->create(setflag, np1, np1, "pair:setflag");
  for (int i = 1; i < np1; i++)
    for (int j = i; j < np1; j++) setflag[i][j] = 0;
  memory->create(cutsq, np1, np1, "pair:cutsq");
  memory->create(d, np1, np1, "pair:d");
  memory->create(eta, np1, np1, "pair:eta");
}

/* ----------------------------------------------------------------------
   pair_coeff I J d eta
------------------------------------------------------------------------- */

void PairHardcoreBase::coeff(int narg, char **arg)
{
  if (narg != 4) error->all(FLERR, "pair_coeff for " + style + " needs I J d eta");
  if (!allocated) allocate();

  int ilo, ihi, jlo, jhi;
  utils::bounds(FLERR, arg[0], 1, atom->ntypes, ilo, ihi, error);
  utils::bounds(FLERR, arg[1], 1, atom->ntypes, jlo, jhi, error);

  const double d_one = utils::numeric(FLERR, arg[2], false, lmp);
  const double eta_one = utils::numeric(FLERR, arg[3], false, lmp);
  if (!std::isfinite(d_one))
    error->all(FLERR, "pair_coeff " + style + ": d = " + arg[2] + " is not a finite number");
  if (!(d_one > 0.0)) error->all(FLERR, "pair_coeff " + style + ": d = " + num(d_one) + " must be > 0");
  if (!(eta_one >= 0.0 && eta_one <= 1.0))
    error->all(FLERR, "pair_coeff " + style + ": eta = " + num(eta_one) + " must be in [0, 1]");

  int count = 0;
  for (int i = ilo; i <= ihi; i++) {
    for (int j = (jlo > i ? jlo : i); j <= jhi; j++) {
      d[i][j] = d_one;
      eta[i][j] = eta_one;
      setflag[i][j] = 1;
      count++;
    }
  }
  if (count == 0) error->all(FLERR, std::string("Incorrect args for pair coefficients"));
  coeffs_set();
}

/* ----------------------------------------------------------------------
   cores act between bonded elements too; the restitution needs the
   relative velocities of ghosts
------------------------------------------------------------------------- */

void PairHardcoreBase::check_setup(const char *why_velocities)
{
  if (force->special_lj[1] != 1.0 || force->special_lj[2] != 1.0 || force->special_lj[3] != 1.0)
    error->all(FLERR, "pair_style " + style + ": hard cores act between bonded elements too; "
                      "use 'special_bonds lj/coul 1.0 1.0 1.0'");
  if (!comm->ghost_velocity)
    error->all(FLERR, "pair_style " + style + " " + why_velocities +
                          " and needs ghost velocities: add 'comm_modify vel yes'");
}

/* ---------------------------------------------------------------------- */

bool PairHardcoreBase::bond_rest_lengths_known() const
{
  const Bond *bond = force->bond;
  if (!bond || atom->nbondtypes <= 0 || !bond->allocated || !bond->setflag) return false;
  for (int b = 1; b <= atom->nbondtypes; b++)
    if (!bond->setflag[b]) return false;
  return true;
}

/* ---------------------------------------------------------------------- */

void PairHardcoreBase::write_restart(FILE *fp)
{
  write_restart_settings(fp);
  // write_restart noinit may come before any pair_coeff: all pairs unset
  const int unset = 0;
  for (int i = 1; i <= atom->ntypes; i++)
    for (int j = i; j <= atom->ntypes; j++) {
      fwrite(allocated ? &setflag[i][j] : &unset, sizeof(int), 1, fp);
      if (allocated && setflag[i][j]) {
        fwrite(&d[i][j], sizeof(double), 1, fp);
        fwrite(&eta[i][j], sizeof(double), 1, fp);
      }
    }
}

/* ---------------------------------------------------------------------- */

void PairHardcoreBase::read_restart(FILE *fp)
{
  read_restart_settings(fp);
  allocate();
  const int me = comm->me;
  for (int i = 1; i <= atom->ntypes; i++)
    for (int j = i; j <= atom->ntypes; j++) {
      if (me == 0) utils::sfread(FLERR, &setflag[i][j], sizeof(int), 1, fp, nullptr, error);
      MPI_Bcast(&setflag[i][j], 1, MPI_INT, 0, world);
      if (setflag[i][j]) {
        if (me == 0) {
          utils::sfread(FLERR, &d[i][j], sizeof(double), 1, fp, nullptr, error);
          utils::sfread(FLERR, &eta[i][j], sizeof(double), 1, fp, nullptr, error);
        }
        MPI_Bcast(&d[i][j], 1, MPI_DOUBLE, 0, world);
        MPI_Bcast(&eta[i][j], 1, MPI_DOUBLE, 0, world);
      }
    }
  coeffs_set();
}

/* ---------------------------------------------------------------------- */

void PairHardcoreBase::check_written_coeffs()
{
  std::string missing;
  for (int i = 1; i <= atom->ntypes; i++)
    if (!allocated || !setflag[i][i]) missing += " " + std::to_string(i);
  if (!missing.empty())
    error->one(FLERR, "pair_style " + style + ": write_data needs pair_coeff I I for every "
                      "atom type; none for type(s)" + missing);
}

/* ---------------------------------------------------------------------- */

void PairHardcoreBase::write_data(FILE *fp)
{
  check_written_coeffs();
  for (int i = 1; i <= atom->ntypes; i++) fprintf(fp, "%d %.15g %.15g\n", i, d[i][i], eta[i][i]);
}

/* ---------------------------------------------------------------------- */

void PairHardcoreBase::write_data_all(FILE *fp)
{
  check_written_coeffs();
  for (int i = 1; i <= atom->ntypes; i++)
    for (int j = i; j <= atom->ntypes; j++) {
      const bool set = setflag[i][j];
      fprintf(fp, "%d %d %.15g %.15g\n", i, j, set ? d[i][j] : 0.5 * (d[i][i] + d[j][j]),
              set ? eta[i][j] : 0.5 * (eta[i][i] + eta[j][j]));
    }
}

/* ---------------------------------------------------------------------- */

void *PairHardcoreBase::extract(const char *str, int &dim)
{
  dim = 2;
  if (strcmp(str, "d") == 0) return (void *) d;
  if (strcmp(str, "eta") == 0) return (void *) eta;
  return nullptr;
}
