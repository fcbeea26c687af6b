/* ----------------------------------------------------------------------
   Fragmentation styles for LAMMPS: pair_style hardcore/impulse.

   Perfectly hard inelastic cores: two elements whose cores meet (centres
   d = r0_i + r0_j apart) collide at that moment with restitution eta
   along the line of centres, tangential velocity kept. The collisions are
   resolved by the internal fix HARDCORE/IMPULSE (fix_hardcore_impulse.cpp)
   between the drift and the forces of each step; this style holds the
   coefficients, asks for the neighbour list the fix searches, and reports
   the approach diagnostics of compute pair. It applies no force and has no
   energy: a hard core stores none.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#include "pair_hardcore_impulse.h"

#include "atom.h"
#include "bond.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "fix_hardcore_impulse.h"
#include "force.h"
#include "fragment_format.h"
#include "memory.h"
#include "modify.h"
#include "neighbor.h"
#include "update.h"
#include "utils.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

using namespace LAMMPS_NS;
using fragment::num;

const char *const PairHardcoreImpulse::FIX_ID = "HARDCORE_IMPULSE";

/* ---------------------------------------------------------------------- */

PairHardcoreImpulse::PairHardcoreImpulse(LAMMPS *lmp) :
    PairHardcoreBase(lmp, "hardcore/impulse"), maxsweeps(DEFAULT_MAXSWEEPS), fix_collide(nullptr)
{
  maxoverlap = DEFAULT_MAXOVERLAP;
}


/* ----------------------------------------------------------------------
   no forces; on energy steps the approach diagnostics
------------------------------------------------------------------------- */

void PairHardcoreImpulse::compute(int eflag, int vflag)
{
  ev_init(eflag, vflag);
  if (eflag_global) approach_diagnostics();
}

/* ----------------------------------------------------------------------
   on energy steps: the internal fix's candidate pairs within contact range
   (closer than d + contact_skin) that approach each other and their
   summed approach energy 0.5 m_red v_n^2 (per rank; compute pair sums
   them), the collisions of this step, and the largest energy of one pair:
   the approach energy of a closing pair in range or of a pair that
   collided in this step, just before its collision (the global maximum)
------------------------------------------------------------------------- */

void PairHardcoreImpulse::approach_diagnostics()
{
  double **x = atom->x;
  double **v = atom->v;
  const int *type = atom->type;
  const double *mass = atom->mass;
  const double *rmass = atom->rmass;
  const int nlocal = atom->nlocal;
  double approaching = 0.0, energy = 0.0, largest = 0.0;

  // the internal fix's candidates: every pair of a local atom within
  // d + skin (a pair with a ghost is held by the ranks of both atoms)
  static const std::vector<int> none;
  const bool current = fix_collide && fix_collide->candidates_current();
  const std::vector<int> &ci = current ? fix_collide->candidate_i() : none;
  const std::vector<int> &cj = current ? fix_collide->candidate_j() : none;
  const int npairs = static_cast<int>(ci.size());
  {
    for (int p = 0; p < npairs; p++) {
      const int i = ci[p], j = cj[p];
      const int itype = type[i];
      const double mi = rmass ? rmass[i] : mass[itype];
      const int jtype = type[j];
      const double delx = x[i][0] - x[j][0];
      const double dely = x[i][1] - x[j][1];
      const double delz = x[i][2] - x[j][2];
      const double rsq = delx * delx + dely * dely + delz * delz;
      const double reach = d[itype][jtype] + contact_skin;
      if (rsq >= reach * reach || rsq <= 0.0) continue;
      const double vdotr = (v[i][0] - v[j][0]) * delx + (v[i][1] - v[j][1]) * dely +
          (v[i][2] - v[j][2]) * delz;
      if (vdotr >= 0.0) continue;
      const double share = j < nlocal ? 1.0 : 0.5;
      const double mj = rmass ? rmass[j] : mass[jtype];
      const double closing = 0.5 * (mi * mj / (mi + mj)) * vdotr * vdotr / rsq;
      approaching += share;
      energy += share * closing;
      largest = std::max(largest, closing);
    }
  }
  double collisions = 0.0;
  if (fix_collide) {
    collisions = fix_collide->step_collisions();
    largest = std::max(largest, fix_collide->step_max_energy());
  }
  pvector[APPROACHING] = approaching;
  pvector[APPROACH_ENERGY] = energy;
  pvector[IN_CONTACT] = collisions;
  // compute pair sums the vector over ranks: each rank holds its share of
  // the global maximum, so that the sum is the maximum
  double global = 0.0;
  MPI_Allreduce(&largest, &global, 1, MPI_DOUBLE, MPI_MAX, world);
  pvector[MAX_PAIR_ENERGY] = global / comm->nprocs;
}


/* ----------------------------------------------------------------------
   pair_style hardcore/impulse [maxsweeps N] [maxoverlap L] [contactskin S]
------------------------------------------------------------------------- */

void PairHardcoreImpulse::settings(int narg, char **arg)
{
  // LAMMPS reuses the instance when pair_style names the same style again:
  // keywords left out go back to their defaults
  maxsweeps = DEFAULT_MAXSWEEPS;
  maxoverlap = DEFAULT_MAXOVERLAP;
  contact_skin_user = -1.0;
  int iarg = 0;
  while (iarg < narg) {
    if (iarg + 2 > narg)
      error->all(FLERR, std::string("pair_style hardcore/impulse: ") + arg[iarg] +
                            " needs a value");
    if (strcmp(arg[iarg], "maxsweeps") == 0) {
      maxsweeps = utils::inumeric(FLERR, arg[iarg + 1], false, lmp);
      if (maxsweeps < 1)
        error->all(FLERR, std::string("pair_style hardcore/impulse: maxsweeps = ") +
                              arg[iarg + 1] + " must be >= 1");
    } else {
      const double value = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
      if (!std::isfinite(value))
        error->all(FLERR, std::string("pair_style hardcore/impulse: ") + arg[iarg] + " = " +
                              arg[iarg + 1] + " is not a finite number");
      if (strcmp(arg[iarg], "maxoverlap") == 0) {
        if (!(value > 0.0 && value < 1.0))
          error->all(FLERR, "pair_style hardcore/impulse: maxoverlap = " + num(value) +
                                " must be in (0, 1)");
        maxoverlap = value;
      } else if (strcmp(arg[iarg], "contactskin") == 0) {
        if (!(value >= 0.0))
          error->all(FLERR, "pair_style hardcore/impulse: contactskin = " + num(value) +
                                " must be >= 0 (0: the contact list anew at every step)");
        contact_skin_user = value;
      } else {
        error->all(FLERR, std::string("pair_style hardcore/impulse: unknown keyword ") +
                              arg[iarg] + " (allowed: maxsweeps, maxoverlap, contactskin)");
      }
    }
    iarg += 2;
  }
}


/* ----------------------------------------------------------------------
   checks of the set-up, the contact skin, the internal fix
------------------------------------------------------------------------- */

void PairHardcoreImpulse::init_style()
{
  check_setup("resolves collisions from relative velocities");
  if (utils::strmatch(update->integrate_style, "^respa"))
    error->all(FLERR, std::string("pair_style hardcore/impulse does not support run_style respa"));
  // no neighbour list from LAMMPS: the internal fix finds its pairs with a
  // sparse cell list (LAMMPS bins the whole shrink-wrapped box)

  // automatic contact skin: half the gap between the longest contact
  // distance and the shortest bond rest length, so that bonded neighbours
  // at rest stay out of the per-step search; without bonds 0 (the
  // contact list built anew at every step)
  contact_skin = 0.0;
  if (contact_skin_user >= 0.0) {
    contact_skin = contact_skin_user;
  } else if (bond_rest_lengths_known()) {
    double dmax = 0.0;
    for (int i = 1; i <= atom->ntypes; i++)
      for (int j = i; j <= atom->ntypes; j++)
        if (setflag[i][j] || (setflag[i][i] && setflag[j][j]))
          dmax = std::max(dmax, setflag[i][j] ? d[i][j] : 0.5 * (d[i][i] + d[j][j]));
    double rmin = -1.0;
    for (int b = 1; b <= atom->nbondtypes; b++) {
      const double r0 = force->bond->equilibrium_distance(b);
      if (rmin < 0.0 || r0 < rmin) rmin = r0;
    }
    if (rmin > dmax) contact_skin = 0.5 * (rmin - dmax);
  }
  // the contact list is a subset of the candidates: no wider than them
  if (contact_skin >= neighbor->skin) contact_skin = 0.0;
  ensure_fix();
}

/* ----------------------------------------------------------------------
   the internal fix that resolves the collisions, created as soon as there
   is a box (pair_coeff, the data file, read_restart), so that thermo_style
   and variables can refer to f_HARDCORE_IMPULSE before the first run
------------------------------------------------------------------------- */

void PairHardcoreImpulse::ensure_fix()
{
  if (!domain->box_exist) return;
  int ifix = modify->find_fix(FIX_ID);
  if (ifix < 0) {
    modify->add_fix(std::string(FIX_ID) + " all HARDCORE/IMPULSE");
    ifix = modify->find_fix(FIX_ID);
  }
  fix_collide = dynamic_cast<FixHardcoreImpulse *>(modify->fix[ifix]);
  if (!fix_collide)
    error->all(FLERR, std::string("Fix ID ") + FIX_ID +
                          " is reserved for the internal fix of pair_style hardcore/impulse; the "
                          "fix of style " + modify->fix[ifix]->style + " with this ID needs another ID");
}


/* ---------------------------------------------------------------------- */

double PairHardcoreImpulse::init_one(int i, int j)
{
  if (setflag[i][j] == 0) {
    // mixed contact: d = r0_i + r0_j, restitution the mean of the two
    d[i][j] = 0.5 * (d[i][i] + d[j][j]);
    eta[i][j] = 0.5 * (eta[i][i] + eta[j][j]);
  }
  d[j][i] = d[i][j];
  eta[j][i] = eta[i][j];
  return d[i][j];
}



/* ---------------------------------------------------------------------- */

void PairHardcoreImpulse::write_restart_settings(FILE *fp)
{
  fwrite(&maxsweeps, sizeof(int), 1, fp);
  fwrite(&maxoverlap, sizeof(double), 1, fp);
  fwrite(&contact_skin_user, sizeof(double), 1, fp);
}

/* ---------------------------------------------------------------------- */

void PairHardcoreImpulse::read_restart_settings(FILE *fp)
{
  if (comm->me == 0) {
    utils::sfread(FLERR, &maxsweeps, sizeof(int), 1, fp, nullptr, error);
    utils::sfread(FLERR, &maxoverlap, sizeof(double), 1, fp, nullptr, error);
    utils::sfread(FLERR, &contact_skin_user, sizeof(double), 1, fp, nullptr, error);
  }
  MPI_Bcast(&maxsweeps, 1, MPI_INT, 0, world);
  MPI_Bcast(&maxoverlap, 1, MPI_DOUBLE, 0, world);
  MPI_Bcast(&contact_skin_user, 1, MPI_DOUBLE, 0, world);
}




/* ----------------------------------------------------------------------
   a hard core has neither force nor energy (the collisions are velocity
   changes, made by the internal fix)
------------------------------------------------------------------------- */

double PairHardcoreImpulse::single(int /*i*/, int /*j*/, int /*itype*/, int /*jtype*/,
                                   double /*rsq*/, double /*factor_coul*/, double /*factor_lj*/,
                                   double &fforce)
{
  fforce = 0.0;
  return 0.0;
}


/* ---------------------------------------------------------------------- */

double PairHardcoreImpulse::memory_usage()
{
  double bytes = Pair::memory_usage();
  if (allocated) {
    const double np1 = atom->ntypes + 1;
    bytes += np1 * np1 * (sizeof(int) + 3 * sizeof(double));
  }
  bytes += (double) nextra * sizeof(double);
  return bytes;
}
