/* ----------------------------------------------------------------------
   Fragmentation styles for LAMMPS: pair_style hardcore/inelastic.

   A stiff linear spring-dashpot acting along the line of centres of two
   elements closer than their contact distance d. The damping ratio is set
   so that the normal relative velocity after a collision is -eta times the
   one before, at any speed; the stiffness so that an approach at vmax
   compresses the pair by at most a fraction `overlap` of d.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#include "pair_hardcore_inelastic.h"

#include "atom.h"
#include "bond.h"
#include "comm.h"
#include "error.h"
#include "fragment_format.h"
#include "force.h"
#include "memory.h"
#include "modify.h"
#include "fix.h"
#include "fix_nve_subcycle.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "update.h"
#include "utils.h"

#include <algorithm>
#include <cmath>
#include <cstring>

using namespace LAMMPS_NS;
using fragment::num;

namespace {
constexpr double PI = 3.14159265358979323846;

// damping ratio of a linear spring-dashpot whose restitution is eta
// (continuous time)
double damping_ratio(double restitution)
{
  if (restitution <= 0.0) return 1.0;    // critical damping: no rebound
  const double lne = log(restitution);
  return -lne / sqrt(PI * PI + lne * lne);
}

// head-on restitution of the contact as LAMMPS integrates it: velocity
// Verlet, the dashpot acting on the half-step velocity, in units where
// omega = 1 (so dt = omega dt); averaged over where in a step the contact
// begins
double discrete_restitution(double zeta, double wdt)
{
  constexpr int PHASES = 64;    // within 3e-4 of the mean over 256
  const int maxsteps = static_cast<int>(100.0 / wdt) + 100;
  double sum = 0.0;
  for (int k = 0; k < PHASES; k++) {
    double u = 1.0;                               // d(overlap)/dt, approaching
    double delta = -(k + 0.5) / PHASES * wdt;    // the contact begins in step 1
    double a = 0.0;
    for (int n = 0; n < maxsteps; n++) {
      const double uhalf = u + 0.5 * wdt * a;
      delta += wdt * uhalf;
      a = (delta > 0.0) ? -(delta + 2.0 * zeta * uhalf) : 0.0;
      u = uhalf + 0.5 * wdt * a;
      if (n > 0 && delta < 0.0 && u < 0.0) break;    // separated
    }
    sum += -u;
  }
  return sum / PHASES;
}

// damping ratio whose discrete restitution at omega dt = wdt is eta: the
// continuous-time ratio gives 0.18 for eta = 0.2 at omega dt = 0.2
double calibrated_damping_ratio(double restitution, double wdt)
{
  if (restitution <= 0.0 || restitution >= 1.0 || wdt < 1.0e-3)
    return damping_ratio(restitution);
  double lo = 0.0, hi = 1.0;    // restitution falls as zeta grows
  for (int it = 0; it < 40; it++) {
    const double mid = 0.5 * (lo + hi);
    if (discrete_restitution(mid, wdt) > restitution) lo = mid;
    else hi = mid;
  }
  return 0.5 * (lo + hi);
}
}    // namespace

/* ---------------------------------------------------------------------- */

PairHardcoreInelastic::PairHardcoreInelastic(LAMMPS *lmp) :
    PairHardcoreBase(lmp, "hardcore/inelastic"), vmax(DEFAULT_VMAX), overlap(DEFAULT_OVERLAP),
    zeta(nullptr), omega(nullptr), substeps(1), subcycle_fix(nullptr), contact_ncalls(-1)
{
  maxoverlap = DEFAULT_MAXOVERLAP;
}

/* ---------------------------------------------------------------------- */

PairHardcoreInelastic::~PairHardcoreInelastic()
{
  if (allocated) {
    memory->destroy(zeta);
    memory->destroy(omega);
  }
}

/* ----------------------------------------------------------------------
   number of atoms to visit for contacts
------------------------------------------------------------------------- */

int PairHardcoreInelastic::candidate_atoms() const
{
  // with the contact list, only atoms that have candidates are visited
  return contact_skin > 0.0 ? static_cast<int>(contact_atoms.size()) : list->inum;
}

/* ----------------------------------------------------------------------
   atom i of visit n (0 .. candidate_atoms() - 1) and its contact candidates
------------------------------------------------------------------------- */

int PairHardcoreInelastic::candidates(int n, const int *&jlist, int &jnum) const
{
  if (contact_skin > 0.0) {
    const int ii = contact_atoms[n];
    jlist = contact_j.data() + contact_first[ii];
    jnum = contact_first[ii + 1] - contact_first[ii];
    return list->ilist[ii];
  }
  const int i = list->ilist[n];
  jlist = list->firstneigh[i];
  jnum = list->numneigh[i];
  return i;
}

/* ----------------------------------------------------------------------
   contact forces F = m_red (omega^2 delta - 2 zeta omega v_n) along the
   line of centres, delta = d - r the overlap, v_n the normal relative
   velocity (positive when separating)
------------------------------------------------------------------------- */

void PairHardcoreInelastic::compute(int eflag, int vflag)
{
  ev_init(eflag, vflag);

  double **x = atom->x;
  double **v = atom->v;
  double **f = atom->f;
  const int *type = atom->type;
  const double *mass = atom->mass;
  const double *rmass = atom->rmass;
  const int nlocal = atom->nlocal;
  const int newton_pair = force->newton_pair;

  double evdwl = 0.0;

  // fix nve/subcycle applies the contact forces within its substeps: here
  // only the energies of an energy step, over the fix's candidate pairs
  if (subcycle_fix) {
    if (eflag) subcycled_energies();
    return;
  }
  if (contact_skin > 0.0) update_contact_list();

  const int nvisit = candidate_atoms();
  for (int n = 0; n < nvisit; n++) {
    const int *jlist;
    int jnum;
    const int i = candidates(n, jlist, jnum);
    const double xtmp = x[i][0], ytmp = x[i][1], ztmp = x[i][2];
    const int itype = type[i];
    const double mi = rmass ? rmass[i] : mass[itype];
    const double *cutsqi = cutsq[itype];

    for (int jj = 0; jj < jnum; jj++) {
      const int j = jlist[jj] & NEIGHMASK;
      const double delx = xtmp - x[j][0];
      const double dely = ytmp - x[j][1];
      const double delz = ztmp - x[j][2];
      const double rsq = delx * delx + dely * dely + delz * delz;
      const int jtype = type[j];
      if (rsq >= cutsqi[jtype]) continue;

      const double r = sqrt(rsq);
      const double dij = d[itype][jtype];
      const double delta = dij - r;
      if (delta > maxoverlap * dij) overlap_error(i, j, delta / dij);

      const double mj = rmass ? rmass[j] : mass[jtype];
      const double mred = mi * mj / (mi + mj);
      const double w = omega[itype][jtype];
      const double vn = ((v[i][0] - v[j][0]) * delx + (v[i][1] - v[j][1]) * dely +
                         (v[i][2] - v[j][2]) * delz) / r;
      const double fpair = mred * (w * w * delta - 2.0 * zeta[itype][jtype] * w * vn) / r;

      f[i][0] += delx * fpair;
      f[i][1] += dely * fpair;
      f[i][2] += delz * fpair;
      if (newton_pair || j < nlocal) {
        f[j][0] -= delx * fpair;
        f[j][1] -= dely * fpair;
        f[j][2] -= delz * fpair;
      }
      if (eflag) evdwl = 0.5 * mred * w * w * delta * delta;
      if (evflag) ev_tally(i, j, nlocal, newton_pair, evdwl, 0.0, fpair, delx, dely, delz);
    }
  }

  if (vflag_fdotr) virial_fdotr_compute();
  if (eflag_global) approach_diagnostics();
}

/* ----------------------------------------------------------------------
   energies and diagnostics with fix nve/subcycle: the
   elastic energy of every pair of its candidates in contact
------------------------------------------------------------------------- */

void PairHardcoreInelastic::subcycled_energies()
{
  const std::vector<int> *pi, *pj;
  subcycle_fix->candidate_pairs(pi, pj);
  double **x = atom->x;
  const int *type = atom->type;
  const int nlocal = atom->nlocal;
  for (std::size_t p = 0; p < pi->size(); p++) {
    const int i = (*pi)[p], j = (*pj)[p];
    const int itype = type[i], jtype = type[j];
    const double delx = x[i][0] - x[j][0], dely = x[i][1] - x[j][1], delz = x[i][2] - x[j][2];
    const double rsq = delx * delx + dely * dely + delz * delz;
    if (rsq >= cutsq[itype][jtype]) continue;
    const double mi = atom->rmass ? atom->rmass[i] : atom->mass[itype];
    const double mj = atom->rmass ? atom->rmass[j] : atom->mass[jtype];
    const double mred = mi * mj / (mi + mj);
    const double w = omega[itype][jtype];
    const double delta = d[itype][jtype] - sqrt(rsq);
    // a pair with a ghost is held by both ranks (newton off: half each)
    ev_tally(i, j, nlocal, 0, 0.5 * mred * w * w * delta * delta, 0.0, 0.0, delx, dely, delz);
  }
  if (eflag_global) approach_diagnostics();
}

/* ----------------------------------------------------------------------
   the contact force of one pair for fix nve/subcycle: the same spring-
   dashpot as compute(), at the positions and velocities it is given
------------------------------------------------------------------------- */

double PairHardcoreInelastic::contact_fpair(int i, int j, double rsq, const double *del,
                                            const double *vi, const double *vj, double &energy)
{
  const int itype = atom->type[i], jtype = atom->type[j];
  const double mi = atom->rmass ? atom->rmass[i] : atom->mass[itype];
  const double mj = atom->rmass ? atom->rmass[j] : atom->mass[jtype];
  const double r = sqrt(rsq);
  const double dij = d[itype][jtype];
  const double delta = dij - r;
  if (delta > maxoverlap * dij) overlap_error(i, j, delta / dij);
  const double mred = mi * mj / (mi + mj);
  const double w = omega[itype][jtype];
  const double vn = ((vi[0] - vj[0]) * del[0] + (vi[1] - vj[1]) * del[1] + (vi[2] - vj[2]) * del[2]) / r;
  energy = 0.5 * mred * w * w * delta * delta;
  return mred * (w * w * delta - 2.0 * zeta[itype][jtype] * w * vn) / r;
}

/* ----------------------------------------------------------------------
   on energy steps only: pairs of LAMMPS's list within contact range
   (closer than d + contact_skin; d without a contact list) that approach
   each other,
   and their summed approach energy 0.5 m_red v_n^2: what auto-stop needs
   to know whether a contact still to come could break bonds. Per rank;
   compute pair sums them over ranks. Also the largest energy of one pair
   (elastic energy of its overlap plus its approach energy): whether any
   single contact could still break a bond, whatever the size of the body
   (a sum grows with the number of contacts of a vibrating remnant).
------------------------------------------------------------------------- */

void PairHardcoreInelastic::approach_diagnostics()
{
  double **x = atom->x;
  double **v = atom->v;
  const int *type = atom->type;
  const double *mass = atom->mass;
  const double *rmass = atom->rmass;
  const int nlocal = atom->nlocal;
  const int newton_pair = force->newton_pair;
  double approaching = 0.0, energy = 0.0, in_contact = 0.0, largest = 0.0;

  // LAMMPS's full list, not the contact list: a pair may have closed to
  // within d + contact_skin since the contact list was built (with fix
  // nve/subcycle its candidates, every pair within d + the neighbour skin)
  auto visit = [&](int i, int j) {
      const int itype = type[i];
      const double mi = rmass ? rmass[i] : mass[itype];
      const int jtype = type[j];
      const double delx = x[i][0] - x[j][0];
      const double dely = x[i][1] - x[j][1];
      const double delz = x[i][2] - x[j][2];
      const double rsq = delx * delx + dely * dely + delz * delz;
      const double reach = d[itype][jtype] + contact_skin;
      if (rsq >= reach * reach || rsq <= 0.0) return;
      // a pair with a ghost is seen on both ranks unless newton_pair is on
      // (the pairs of fix nve/subcycle: on both ranks always)
      const double share = ((newton_pair && !subcycle_fix) || j < nlocal) ? 1.0 : 0.5;
      const double mj = rmass ? rmass[j] : mass[jtype];
      const double mred = mi * mj / (mi + mj);
      double pair_energy = 0.0;
      if (rsq < cutsq[itype][jtype]) {
        in_contact += share;
        const double w = omega[itype][jtype];
        const double delta = d[itype][jtype] - sqrt(rsq);
        pair_energy = 0.5 * mred * w * w * delta * delta;
      }
      const double vdotr = (v[i][0] - v[j][0]) * delx + (v[i][1] - v[j][1]) * dely +
          (v[i][2] - v[j][2]) * delz;
      if (vdotr < 0.0) {    // closing
        const double closing = 0.5 * mred * vdotr * vdotr / rsq;
        approaching += share;
        energy += share * closing;
        pair_energy += closing;
      }
      largest = std::max(largest, pair_energy);
  };
  if (subcycle_fix) {
    const std::vector<int> *pi, *pj;
    subcycle_fix->candidate_pairs(pi, pj);
    for (std::size_t p = 0; p < pi->size(); p++) visit((*pi)[p], (*pj)[p]);
  } else {
    for (int ii = 0; ii < list->inum; ii++) {
      const int i = list->ilist[ii];
      const int *jlist = list->firstneigh[i];
      for (int jj = 0; jj < list->numneigh[i]; jj++) visit(i, jlist[jj] & NEIGHMASK);
    }
  }
  pvector[APPROACHING] = approaching;
  pvector[APPROACH_ENERGY] = energy;
  pvector[IN_CONTACT] = in_contact;
  // compute pair sums the vector over ranks: each rank holds its share of
  // the global maximum, so that the sum is the maximum
  double global = 0.0;
  MPI_Allreduce(&largest, &global, 1, MPI_DOUBLE, MPI_MAX, world);
  pvector[MAX_PAIR_ENERGY] = global / comm->nprocs;
}

/* ----------------------------------------------------------------------
   rebuild the contact list if LAMMPS rebuilt its list or some atom has
   moved more than contact_skin / 2 since the last build: a pair left out
   was farther than d + contact_skin apart, so it cannot be in contact
   before that (collective: every rank takes part in the decision)
------------------------------------------------------------------------- */

void PairHardcoreInelastic::update_contact_list()
{
  double **x = atom->x;
  const int nlocal = atom->nlocal;
  int stale = (neighbor->ncalls != contact_ncalls) ||
      (static_cast<int>(contact_first.size()) != list->inum + 1);
  if (!stale && nlocal > 0) {
    // atom->x is one contiguous block; counting (not a max) keeps the loop
    // free of branches and vectorisable
    const double *__restrict xflat = x[0];
    const double *__restrict x0 = x_at_build.data();
    const double trigger = 0.25 * contact_skin * contact_skin;
    int nfar = 0;
    for (int i = 0; i < nlocal; i++) {
      const double dx = xflat[3 * i] - x0[3 * i];
      const double dy = xflat[3 * i + 1] - x0[3 * i + 1];
      const double dz = xflat[3 * i + 2] - x0[3 * i + 2];
      nfar += (dx * dx + dy * dy + dz * dz > trigger);
    }
    stale = nfar > 0;
  }
  int stale_any = stale;
  if (comm->nprocs > 1) MPI_Allreduce(&stale, &stale_any, 1, MPI_INT, MPI_MAX, world);
  if (!stale_any) return;

  const int *type = atom->type;
  const int inum = list->inum;
  const int *ilist = list->ilist;
  const int *numneigh = list->numneigh;
  int **firstneigh = list->firstneigh;
  contact_first.assign(inum + 1, 0);
  contact_j.clear();
  contact_atoms.clear();
  for (int ii = 0; ii < inum; ii++) {
    const int i = ilist[ii];
    const int itype = type[i];
    const int *jlist = firstneigh[i];
    for (int jj = 0; jj < numneigh[i]; jj++) {
      const int j = jlist[jj] & NEIGHMASK;
      const double delx = x[i][0] - x[j][0];
      const double dely = x[i][1] - x[j][1];
      const double delz = x[i][2] - x[j][2];
      const double reach = d[itype][type[j]] + contact_skin;
      if (delx * delx + dely * dely + delz * delz < reach * reach) contact_j.push_back(j);
    }
    contact_first[ii + 1] = contact_j.size();
    if (contact_first[ii + 1] > contact_first[ii]) contact_atoms.push_back(ii);
  }
  x_at_build.resize(3 * static_cast<std::size_t>(nlocal));
  for (int i = 0; i < nlocal; i++)
    for (int k = 0; k < 3; k++) x_at_build[3 * i + k] = x[i][k];
  contact_ncalls = neighbor->ncalls;
}

/* ----------------------------------------------------------------------
   an overlap this deep means the pair approached faster than vmax
------------------------------------------------------------------------- */

void PairHardcoreInelastic::overlap_error(int i, int j, double ratio)
{
  const double w = omega[atom->type[i]][atom->type[j]];
  error->one(FLERR,
             "pair hardcore/inelastic: overlap of atoms " + std::to_string(atom->tag[i]) +
                 " and " + std::to_string(atom->tag[j]) + " at step " +
                 std::to_string(update->ntimestep) + " is " + num(ratio) +
                 " of the contact distance, above maxoverlap = " + num(maxoverlap) +
                 ": they approached faster than vmax = " + num(vmax) +
                 ". Raise vmax, and keep the timestep below " + num(OMEGA_DT_ACCURATE / w) +
                 " * vmax_old / vmax_new");
}

/* ---------------------------------------------------------------------- */

void PairHardcoreInelastic::allocate()
{
  PairHardcoreBase::allocate();
  const int np1 = atom->ntypes + 1;
  memory->create(zeta, np1, np1, "pair:zeta");
  memory->create(omega, np1, np1, "pair:omega");
}

/* ----------------------------------------------------------------------
   pair_style hardcore/inelastic [vmax V] [overlap F] [maxoverlap L]
------------------------------------------------------------------------- */

void PairHardcoreInelastic::settings(int narg, char **arg)
{
  // LAMMPS reuses the instance when pair_style names the same style again:
  // keywords left out go back to their defaults
  vmax = DEFAULT_VMAX;
  overlap = DEFAULT_OVERLAP;
  maxoverlap = DEFAULT_MAXOVERLAP;
  contact_skin_user = -1.0;
  int iarg = 0;
  while (iarg < narg) {
    if (iarg + 2 > narg)
      error->all(FLERR, std::string("pair_style hardcore/inelastic: ") + arg[iarg] +
                     " needs a value");
    const double value = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
    // utils::numeric refuses "nan" and "inf" but reads 1e400 as inf
    if (!std::isfinite(value))
      error->all(FLERR, std::string("pair_style hardcore/inelastic: ") + arg[iarg] + " = " +
                     arg[iarg + 1] + " is not a finite number");
    if (strcmp(arg[iarg], "vmax") == 0) vmax = value;
    else if (strcmp(arg[iarg], "overlap") == 0) overlap = value;
    else if (strcmp(arg[iarg], "maxoverlap") == 0) maxoverlap = value;
    else if (strcmp(arg[iarg], "contactskin") == 0) {
      if (!(value >= 0.0))
        error->all(FLERR, "pair_style hardcore/inelastic: contactskin = " + num(value) +
                              " must be >= 0 (0: use the neighbour list as it is)");
      contact_skin_user = value;
    } else
      error->all(FLERR, std::string("pair_style hardcore/inelastic: unknown keyword ") +
                     arg[iarg] + " (allowed: vmax, overlap, maxoverlap, contactskin)");
    iarg += 2;
  }
  if (!(vmax > 0.0))
    error->all(FLERR, "pair_style hardcore/inelastic: vmax = " + num(vmax) + " must be > 0");
  if (!(overlap > 0.0 && overlap < 1.0))
    error->all(FLERR,
               "pair_style hardcore/inelastic: overlap = " + num(overlap) + " must be in (0, 1)");
  if (!(maxoverlap > overlap && maxoverlap < 1.0))
    error->all(FLERR,
               "pair_style hardcore/inelastic: maxoverlap = " + num(maxoverlap) +
                   " must be in (overlap, 1) with overlap = " + num(overlap));
  // a changed vmax or overlap changes omega of pairs already set
  if (allocated)
    for (int i = 1; i <= atom->ntypes; i++)
      for (int j = i; j <= atom->ntypes; j++)
        if (setflag[i][j]) omega[i][j] = vmax / (overlap * d[i][j]);
}


/* ----------------------------------------------------------------------
   checks of the set-up: cores act on every pair, bonded or not; the
   dashpot needs ghost velocities; the timestep must resolve a contact
------------------------------------------------------------------------- */

void PairHardcoreInelastic::init_style()
{
  check_setup("damps the normal relative velocity");

  // contacts integrated in substeps by fix nve/subcycle: the damping is
  // calibrated, and the stiffness checked, for the substep; the fix finds
  // the pairs itself (LAMMPS's binned list spans the growing box)
  substeps = 1;
  subcycle_fix = nullptr;
  for (int k = 0; k < modify->nfix; k++)
    if (utils::strmatch(modify->fix[k]->style, "^nve/subcycle$")) {
      auto *fix = dynamic_cast<FixNVESubcycle *>(modify->fix[k]);
      if (!fix) continue;
      substeps = fix->substeps();    // fix nve/subcycle allows only one of itself
      subcycle_fix = fix;
    }
  if (!subcycle_fix) neighbor->request(this, instance_me);
  else if (update->whichflag == 2)
    error->all(FLERR, std::string("pair_style hardcore/inelastic with fix nve/subcycle: minimize "
                                  "would see no contact forces (the fix applies them); unfix it first"));

  // automatic contact skin: half the gap between the longest contact
  // distance and the shortest bond rest length, so that bonded neighbours
  // at rest stay out of the per-step loop; none without bonds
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
  if (contact_skin >= neighbor->skin) contact_skin = 0.0;    // LAMMPS's list is as tight
  contact_ncalls = -1;
}


/* ---------------------------------------------------------------------- */

double PairHardcoreInelastic::init_one(int i, int j)
{
  if (setflag[i][j] == 0) {
    // mixed contact: d = r0_i + r0_j, restitution the mean of the two
    d[i][j] = 0.5 * (d[i][i] + d[j][j]);
    eta[i][j] = 0.5 * (eta[i][i] + eta[j][j]);
  }
  omega[i][j] = vmax / (overlap * d[i][j]);
  const double step = update->dt / substeps;    // the contacts' step
  const double wdt = omega[i][j] * step;
  // for the time step of this run (init_one runs again before every run)
  zeta[i][j] = calibrated_damping_ratio(eta[i][j], wdt);

  if (wdt > OMEGA_DT_STABLE)
    error->all(FLERR,
               "pair_style hardcore/inelastic: timestep " + num(step) +
                   (subcycle_fix ? " (of the substeps of fix nve/subcycle)" : "") +
                   " is unstable for the contact of types " + std::to_string(i) + "," +
                   std::to_string(j) + " (omega*dt = " + num(wdt) + " > " +
                   num(OMEGA_DT_STABLE) + "); use timestep <= " +
                   num(OMEGA_DT_ACCURATE / omega[i][j]) + " or lower vmax");
  else if (wdt > OMEGA_DT_ACCURATE && comm->me == 0)
    error->warning(FLERR,
                   "pair_style hardcore/inelastic: timestep " + num(step) +
                       (subcycle_fix ? " (of the substeps of fix nve/subcycle)" : "") +
                       " resolves the contact of types " + std::to_string(i) + "," +
                       std::to_string(j) + " coarsely (omega*dt = " + num(wdt) +
                       "); restitution and overlap errors grow: use timestep <= " +
                       num(OMEGA_DT_ACCURATE / omega[i][j]));

  d[j][i] = d[i][j];
  eta[j][i] = eta[i][j];
  zeta[j][i] = zeta[i][j];
  omega[j][i] = omega[i][j];
  return d[i][j];
}



/* ---------------------------------------------------------------------- */

void PairHardcoreInelastic::write_restart_settings(FILE *fp)
{
  fwrite(&vmax, sizeof(double), 1, fp);
  fwrite(&overlap, sizeof(double), 1, fp);
  fwrite(&maxoverlap, sizeof(double), 1, fp);
  fwrite(&contact_skin_user, sizeof(double), 1, fp);
}

/* ---------------------------------------------------------------------- */

void PairHardcoreInelastic::read_restart_settings(FILE *fp)
{
  if (comm->me == 0) {
    utils::sfread(FLERR, &vmax, sizeof(double), 1, fp, nullptr, error);
    utils::sfread(FLERR, &overlap, sizeof(double), 1, fp, nullptr, error);
    utils::sfread(FLERR, &maxoverlap, sizeof(double), 1, fp, nullptr, error);
    utils::sfread(FLERR, &contact_skin_user, sizeof(double), 1, fp, nullptr, error);
  }
  MPI_Bcast(&contact_skin_user, 1, MPI_DOUBLE, 0, world);
  MPI_Bcast(&vmax, 1, MPI_DOUBLE, 0, world);
  MPI_Bcast(&overlap, 1, MPI_DOUBLE, 0, world);
  MPI_Bcast(&maxoverlap, 1, MPI_DOUBLE, 0, world);
}




/* ----------------------------------------------------------------------
   force and elastic energy of one contact, the formula of compute()
------------------------------------------------------------------------- */

double PairHardcoreInelastic::single(int i, int j, int itype, int jtype, double rsq,
                                     double /*factor_coul*/, double /*factor_lj*/,
                                     double &fforce)
{
  fforce = 0.0;
  if (rsq >= cutsq[itype][jtype]) return 0.0;
  double **x = atom->x;
  double **v = atom->v;
  const double r = sqrt(rsq);
  const double delta = d[itype][jtype] - r;
  const double mi = atom->rmass ? atom->rmass[i] : atom->mass[itype];
  const double mj = atom->rmass ? atom->rmass[j] : atom->mass[jtype];
  const double mred = mi * mj / (mi + mj);
  const double w = omega[itype][jtype];
  double vn = 0.0;
  for (int k = 0; k < 3; k++) vn += (v[i][k] - v[j][k]) * (x[i][k] - x[j][k]);
  vn /= r;
  fforce = mred * (w * w * delta - 2.0 * zeta[itype][jtype] * w * vn) / r;
  return 0.5 * mred * w * w * delta * delta;
}

/* ---------------------------------------------------------------------- */

void *PairHardcoreInelastic::extract(const char *str, int &dim)
{
  dim = 2;
  if (strcmp(str, "omega") == 0) return (void *) omega;
  return PairHardcoreBase::extract(str, dim);
}

/* ----------------------------------------------------------------------
   per-type tables, the contact list and the positions it was built at,
   on top of Pair's per-atom energy and virial arrays
------------------------------------------------------------------------- */

double PairHardcoreInelastic::memory_usage()
{
  double bytes = Pair::memory_usage();
  if (allocated) {
    const double np1 = atom->ntypes + 1;
    bytes += np1 * np1 * (sizeof(int) + 5 * sizeof(double));    // setflag, cutsq, d .. omega
  }
  bytes += (double) nextra * sizeof(double);
  bytes += (double) (contact_first.capacity() + contact_j.capacity() + contact_atoms.capacity()) *
      sizeof(int);
  bytes += (double) x_at_build.capacity() * sizeof(double);
  return bytes;
}
