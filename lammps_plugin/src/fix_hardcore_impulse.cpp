/* ----------------------------------------------------------------------
   Fragmentation styles for LAMMPS: internal fix HARDCORE/IMPULSE.

   Within a step of velocity Verlet every element flies straight, at the
   half-step velocity, from x - dt v to x. For a pair (a, b) with relative
   position r and velocity w at the end of the drift, the relative path is
   r(t) = r - (dt - t) w. The pair collides at the first t at which
   |r(t)| = d while approaching; the exact inelastic collision of two hard
   spheres at that moment changes the relative velocity by
   -(1 + eta) (w . n) n, n = r(t)/d, shared as an impulse P = m_red times
   that (element a gets +P/m_a, b -P/m_b), and from then on the pair flies
   apart, so that at the end of the step each element is displaced by
   (dt - t) times its velocity change. Momentum and angular momentum are
   conserved exactly, the kinetic energy falls by
   (1 - eta^2) m_red (w . n)^2 / 2, the tangential velocity is kept.

   An element can meet several others within one step. The collisions are
   resolved in sweeps: in each, every candidate collision gets the key
   (time, smaller tag, larger tag); a collision is resolved in this sweep
   if its key is the smallest of every collision of both its elements.
   Those collisions share no element, so each is the exact two-body
   collision; an element's path after its collision starts at the
   collision time (tau), and the next sweep looks for collisions on the
   new paths. Sweeps repeat until no candidate is left (or maxsweeps). The
   keys depend only on the atoms, not on the ranks or the list order, so
   the same collisions happen in the same order on any number of ranks.
   Every resolved collision is a two-body inelastic one: the kinetic
   energy never rises.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#include "fix_hardcore_impulse.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "fragment_format.h"
#include "lammps_compat.h"
#include "memory.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "pair_hardcore_impulse.h"
#include "update.h"
#include "utils.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

using namespace LAMMPS_NS;
using namespace FixConst;
using fragment::num;

namespace {
constexpr double INF = std::numeric_limits<double>::infinity();
// a pair approaches when w . r < -APPROACH_EPS |w| |r|: below that the
// normal speed is round-off of a collision just resolved (eta = 0) or of
// a grazing pass
constexpr double APPROACH_EPS = 1.0e-10;
// per-atom values of the two communications: (time, tag, tag); a flag,
// then x (or its change), v, tau
constexpr int KEY_SIZE = 3;
constexpr int STATE_SIZE = 8;

bool key_less(double t1, double a1, double b1, double t2, double a2, double b2)
{
  if (t1 != t2) return t1 < t2;
  if (a1 != a2) return a1 < a2;
  return b1 < b2;
}
}    // namespace

/* ---------------------------------------------------------------------- */

FixHardcoreImpulse::FixHardcoreImpulse(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), pair(nullptr), built_ncalls(-1), built_nlocal(-1), nmax(0),
    tau(nullptr), minkey(nullptr), shift(nullptr), tau_stamp(nullptr), key_stamp(nullptr),
    changed_stamp(nullptr), step_id(0), stamp_counter(0), key_id(-1), change_id(-1), comm_mode(COMM_KEYS), step_count(0.0),
    step_max(0.0), total_count(0.0), total_dissipated(0.0), last_sweeps(0), capped_steps(0),
    vector_step(-1), nbuilds(0), total_sweeps(0), nrebuilds_within(0), overflow(0)
{
  if (narg != 3)
    error->all(FLERR, std::string("Illegal fix HARDCORE/IMPULSE command: takes no arguments"));
  vector_flag = 1;
  size_vector = NVECTOR;
  global_freq = 1;
  extvector = 0;
  comm_forward = STATE_SIZE;
  comm_reverse = STATE_SIZE;
  vector_values[0] = vector_values[1] = vector_values[2] = 0.0;
}

/* ---------------------------------------------------------------------- */

FixHardcoreImpulse::~FixHardcoreImpulse()
{
  memory->destroy(tau);
  memory->destroy(minkey);
  memory->destroy(shift);
  memory->destroy(tau_stamp);
  memory->destroy(key_stamp);
  memory->destroy(changed_stamp);
}

/* ---------------------------------------------------------------------- */

int FixHardcoreImpulse::setmask()
{
  return PRE_FORCE;
}

/* ---------------------------------------------------------------------- */

void FixHardcoreImpulse::init()
{
  pair = dynamic_cast<PairHardcoreImpulse *>(force->pair_match("hardcore/impulse", 1));
  if (!pair)
    error->all(FLERR, std::string("fix HARDCORE/IMPULSE is created by pair_style hardcore/impulse "
                                  "and needs it (alone or as a sub-style of pair_style hybrid)"));
  if (utils::strmatch(update->integrate_style, "^respa"))
    error->all(FLERR, std::string("pair_style hardcore/impulse does not support run_style respa: "
                                  "its collisions happen between the drift and the forces of a "
                                  "velocity Verlet step"));
  built_ncalls = -1;
}

/* ----------------------------------------------------------------------
   nothing collides in the set-up: positions and velocities are those of
   the start, not of a drift
------------------------------------------------------------------------- */

void FixHardcoreImpulse::setup(int /*vflag*/)
{
  step_count = step_max = 0.0;
  last_sweeps = 0;
}

/* ---------------------------------------------------------------------- */

void FixHardcoreImpulse::grow(int n)
{
  if (n <= nmax) return;
  const int old = nmax;
  nmax = n;
  memory->grow(tau, nmax, "hardcore/impulse:tau");
  memory->grow(minkey, KEY_SIZE * nmax, "hardcore/impulse:minkey");
  memory->grow(shift, 3 * nmax, "hardcore/impulse:shift");
  memory->grow(tau_stamp, nmax, "hardcore/impulse:tau_stamp");
  memory->grow(key_stamp, nmax, "hardcore/impulse:key_stamp");
  memory->grow(changed_stamp, nmax, "hardcore/impulse:changed_stamp");
  for (int i = old; i < nmax; i++) tau_stamp[i] = key_stamp[i] = changed_stamp[i] = -1;
}

/* ----------------------------------------------------------------------
   the contact list is complete for this step while every atom's path
   within the step stays within contact_skin / 2 of where it was at the
   build: its ends do (the path is straight). Collective.
------------------------------------------------------------------------- */

bool FixHardcoreImpulse::contact_list_stale(double dt) const
{
  const int nlocal = atom->nlocal;
  int stale = (neighbor->ncalls != built_ncalls) || (nlocal != built_nlocal) ||
      !(pair->contact_skin > 0.0);
  if (!stale && nlocal > 0) {
    const double *__restrict xf = atom->x[0];
    const double *__restrict vf = atom->v[0];
    const double *__restrict x0 = x_at_build.data();
    const double trigger = 0.25 * pair->contact_skin * pair->contact_skin;
    int nfar = 0;
    for (int i = 0; i < nlocal; i++) {
      const double ex = xf[3 * i] - x0[3 * i];
      const double ey = xf[3 * i + 1] - x0[3 * i + 1];
      const double ez = xf[3 * i + 2] - x0[3 * i + 2];
      const double sx = ex - dt * vf[3 * i];
      const double sy = ey - dt * vf[3 * i + 1];
      const double sz = ez - dt * vf[3 * i + 2];
      nfar += (ex * ex + ey * ey + ez * ez > trigger) | (sx * sx + sy * sy + sz * sz > trigger);
    }
    stale = nfar > 0;
  }
  int stale_any = stale;
  if (comm->nprocs > 1) MPI_Allreduce(&stale, &stale_any, 1, MPI_INT, MPI_MAX, world);
  return stale_any != 0;
}

/* ----------------------------------------------------------------------
   rebuild from the pair style's neighbour list: the pairs whose closest
   approach on their current paths (from max(tau_i, tau_j) to the end of
   the step) is below d + contact_skin
------------------------------------------------------------------------- */

void FixHardcoreImpulse::build_contact_list(double dt)
{
  double **x = atom->x;
  double **v = atom->v;
  const int *type = atom->type;
  const int nlocal = atom->nlocal;
  const int nall = nlocal + atom->nghost;
  NeighList *list = pair->list;
  const double skin = std::max(pair->contact_skin, 0.0);
  // a pair farther apart than reach + dt (|v_i| + |v_j|) at the end of
  // the drift cannot have come closer than reach during it
  double vsq = 0.0;
  for (int i = 0; i < nall; i++)
    vsq = std::max(vsq, v[i][0] * v[i][0] + v[i][1] * v[i][1] + v[i][2] * v[i][2]);
  const double travel = 2.0 * dt * sqrt(vsq);
  contact_i.clear();
  contact_j.clear();
  for (int ii = 0; ii < list->inum; ii++) {
    const int i = list->ilist[ii];
    const int *jlist = list->firstneigh[i];
    const int jnum = list->numneigh[i];
    const double *di = pair->d[type[i]];
    const double xi = x[i][0], yi = x[i][1], zi = x[i][2];
    for (int jj = 0; jj < jnum; jj++) {
      const int j = jlist[jj] & NEIGHMASK;
      const double rx = xi - x[j][0];
      const double ry = yi - x[j][1];
      const double rz = zi - x[j][2];
      const double rsq = rx * rx + ry * ry + rz * rz;
      const double reach = di[type[j]] + skin;
      const double far = reach + travel;
      if (rsq >= far * far) continue;
      const double wx = v[i][0] - v[j][0];
      const double wy = v[i][1] - v[j][1];
      const double wz = v[i][2] - v[j][2];
      // closest approach of r - s w, 0 <= s <= rest (s: time before the end)
      const double rest = dt - std::max(atom_tau(i), atom_tau(j));
      const double ww = wx * wx + wy * wy + wz * wz;
      double s = ww > 0.0 ? (rx * wx + ry * wy + rz * wz) / ww : 0.0;
      s = std::min(std::max(s, 0.0), rest);
      const double cx = rx - s * wx, cy = ry - s * wy, cz = rz - s * wz;
      if (cx * cx + cy * cy + cz * cz < reach * reach) {
        contact_i.push_back(i);
        contact_j.push_back(j);
      }
    }
  }
  // contacts of each atom (local and ghost), for the sweeps after the first
  const int ncontacts = static_cast<int>(contact_i.size());
  atom_first.assign(nall + 1, 0);
  for (int c = 0; c < ncontacts; c++) {
    atom_first[contact_i[c] + 1]++;
    atom_first[contact_j[c] + 1]++;
  }
  for (int a = 0; a < nall; a++) atom_first[a + 1] += atom_first[a];
  atom_contacts.resize(2 * ncontacts);
  std::vector<int> fill(atom_first.begin(), atom_first.end() - 1);
  for (int c = 0; c < ncontacts; c++) {
    atom_contacts[fill[contact_i[c]]++] = c;
    atom_contacts[fill[contact_j[c]]++] = c;
  }
  contact_stamp.assign(ncontacts, -1);
  x_at_build.assign(x[0], x[0] + 3 * nlocal);
  nbuilds++;
  built_ncalls = neighbor->ncalls;
  built_nlocal = nlocal;
}

/* ----------------------------------------------------------------------
   contact time of pair (i, j) on the current paths, within
   [max(tau_i, tau_j), dt]; -1 if they do not collide in this step.
   Computed with the atoms in the order of their tags, so that every rank
   that holds the pair gets the same bits.
------------------------------------------------------------------------- */

double FixHardcoreImpulse::collision_time(int i, int j, double dt) const
{
  const tagint *tag = atom->tag;
  const int a = tag[i] < tag[j] ? i : j;
  const int b = a == i ? j : i;
  double **x = atom->x;
  double **v = atom->v;
  const double t0 = std::max(atom_tau(a), atom_tau(b));
  const double rest = dt - t0;
  const double wx = v[a][0] - v[b][0];
  const double wy = v[a][1] - v[b][1];
  const double wz = v[a][2] - v[b][2];
  const double px = (x[a][0] - x[b][0]) - rest * wx;
  const double py = (x[a][1] - x[b][1]) - rest * wy;
  const double pz = (x[a][2] - x[b][2]) - rest * wz;
  const double pq = px * wx + py * wy + pz * wz;
  if (!(pq < 0.0)) return -1.0;    // separating (or at rest) at t0: for good
  const double pp = px * px + py * py + pz * pz;
  const double dij = pair->d[atom->type[a]][atom->type[b]];
  const double d2 = dij * dij;
  // |p + h w|^2 >= pp + 2 h pq >= pp + 2 rest pq for 0 <= h <= rest
  if (pp + 2.0 * rest * pq > d2) return -1.0;
  const double qq = wx * wx + wy * wy + wz * wz;
  // approaching by less than round-off (a collision with eta = 0 just
  // resolved, a grazing pass)
  if (pq * pq <= APPROACH_EPS * APPROACH_EPS * pp * qq) return -1.0;
  if (pp <= d2) return t0;    // overlapping and approaching: at once
  const double disc = pq * pq - qq * (pp - d2);
  if (disc < 0.0) return -1.0;    // passes by
  const double h = (pp - d2) / (sqrt(disc) - pq);
  if (h > rest) return -1.0;    // meets after this step
  return t0 + h;
}

/* ----------------------------------------------------------------------
   the two-body inelastic collision of pair (i, j) at time t of the step
------------------------------------------------------------------------- */

void FixHardcoreImpulse::collide(int i, int j, double t, double dt)
{
  const tagint *tag = atom->tag;
  const int a = tag[i] < tag[j] ? i : j;
  const int b = a == i ? j : i;
  double **x = atom->x;
  double **v = atom->v;
  const int *type = atom->type;
  const double ma = atom->rmass ? atom->rmass[a] : atom->mass[type[a]];
  const double mb = atom->rmass ? atom->rmass[b] : atom->mass[type[b]];
  const double rest = dt - t;
  double w[3], n[3];
  double nn = 0.0;
  for (int k = 0; k < 3; k++) {
    w[k] = v[a][k] - v[b][k];
    n[k] = (x[a][k] - x[b][k]) - rest * w[k];
    nn += n[k] * n[k];
  }
  if (!(nn > 0.0)) return;    // coincident centres: no line of centres
  const double rinv = 1.0 / sqrt(nn);
  double u = 0.0;
  for (int k = 0; k < 3; k++) {
    n[k] *= rinv;
    u += w[k] * n[k];
  }
  if (!(u < 0.0)) return;
  const double e = pair->eta[type[a]][type[b]];
  const double mred = ma * mb / (ma + mb);
  const double impulse = -(1.0 + e) * mred * u;    // > 0, on a along n
  const double share = (force->newton_pair || (a < atom->nlocal && b < atom->nlocal)) ? 1.0 : 0.5;
  for (int k = 0; k < 3; k++) {
    const double p = impulse * n[k];
    const double dva = p / ma, dvb = -p / mb;
    v[a][k] += dva;
    v[b][k] += dvb;
    x[a][k] += rest * dva;
    x[b][k] += rest * dvb;
    shift[3 * a + k] = rest * dva;
    shift[3 * b + k] = rest * dvb;
  }
  tau[a] = tau[b] = t;
  tau_stamp[a] = tau_stamp[b] = step_id;
  mark_changed(a);
  mark_changed(b);
  check_reach(a);
  check_reach(b);
  const double approach = 0.5 * mred * u * u;
  step_count += share;
  step_max = std::max(step_max, approach);
  total_dissipated += share * (1.0 - e * e) * approach;
}

/* ---------------------------------------------------------------------- */

bool FixHardcoreImpulse::key_is(int i, double t, double ta, double tb) const
{
  if (key_stamp[i] != key_id) return false;
  const double *k = minkey + KEY_SIZE * i;
  return k[0] == t && k[1] == ta && k[2] == tb;
}

void FixHardcoreImpulse::merge_key(int i, double t, double ta, double tb)
{
  double *k = minkey + KEY_SIZE * i;
  if (key_stamp[i] != key_id || key_less(t, ta, tb, k[0], k[1], k[2])) {
    k[0] = t;
    k[1] = ta;
    k[2] = tb;
    key_stamp[i] = key_id;
  }
}

/* ----------------------------------------------------------------------
   a pair that starts the step deeper than maxoverlap d: collisions were
   missed (an approach far faster than the time step allows)
------------------------------------------------------------------------- */

void FixHardcoreImpulse::check_start_overlap(int i, int j, double dt)
{
  double **x = atom->x;
  double **v = atom->v;
  double pp = 0.0;
  for (int k = 0; k < 3; k++) {
    const double p = (x[i][k] - x[j][k]) - dt * (v[i][k] - v[j][k]);
    pp += p * p;
  }
  const double dij = pair->d[atom->type[i]][atom->type[j]];
  const double limit = (1.0 - pair->maxoverlap) * dij;
  if (pp < limit * limit) {
    const double ratio = 1.0 - sqrt(pp) / dij;
    error->one(FLERR, "pair_style hardcore/impulse: atoms " + std::to_string(atom->tag[i]) +
                          " and " + std::to_string(atom->tag[j]) + " overlap by " + num(ratio) +
                          " of the contact distance at the start of step " +
                          std::to_string(update->ntimestep) + ", above maxoverlap = " +
                          num(pair->maxoverlap) +
                          ": collisions were missed; shorten the timestep");
  }
}

/* ----------------------------------------------------------------------
   the collisions of this step, after the drift and LAMMPS's communication
   of the new positions and velocities, before the forces
------------------------------------------------------------------------- */

void FixHardcoreImpulse::pre_force(int /*vflag*/)
{
  const double dt = update->dt;
  step_count = step_max = 0.0;
  last_sweeps = 0;
  grow(atom->nmax);
  step_id++;
  overflow = 0;
  if (contact_list_stale(dt)) build_contact_list(dt);

  // ghosts need updates from their owners: on several ranks or with
  // periodic images (the same on all ranks)
  const bool ghosts = comm->nprocs > 1 || domain->xperiodic || domain->yperiodic ||
      domain->zperiodic;
  const bool newton = force->newton_pair != 0;
  const tagint *tag = atom->tag;

  // sweep 0 looks at every contact; later sweeps at the candidates of the
  // previous one and at the contacts of atoms changed since
  active.resize(contact_i.size());
  for (std::size_t c = 0; c < active.size(); c++) active[c] = c;
  const int maxsweeps = pair->maxsweeps;
  double remaining = 0.0;
  for (int sweep = 0; sweep <= maxsweeps; sweep++) {
    double ncand_all = 0.0;
    for (int pass = 0; pass < 2; pass++) {
      key_id = ++stamp_counter;
      candidates.clear();
      event_time.resize(contact_i.size());
      for (const int c : active) {
        const int i = contact_i[c], j = contact_j[c];
        const double t = collision_time(i, j, dt);
        event_time[c] = t;
        if (t < 0.0) continue;
        // overlapping at the start of the step: how deep
        if (sweep == 0 && t == 0.0) check_start_overlap(i, j, dt);
        candidates.push_back(c);
        const double ta = std::min(tag[i], tag[j]), tb = std::max(tag[i], tag[j]);
        merge_key(i, t, ta, tb);
        merge_key(j, t, ta, tb);
      }
      double mine[2] = {static_cast<double>(candidates.size()), static_cast<double>(overflow)};
      double all[2] = {mine[0], mine[1]};
      if (comm->nprocs > 1) MPI_Allreduce(mine, all, 2, MPI_DOUBLE, MPI_SUM, world);
      ncand_all = all[0];
      if (all[1] == 0.0 || pass == 1) break;
      // a collision moved some atom beyond the contact skin's reach: its new
      // path may meet atoms the list left out
      overflow = 0;
      build_contact_list(dt);
      active.resize(contact_i.size());
      for (std::size_t c = 0; c < active.size(); c++) active[c] = c;
      nrebuilds_within++;
    }
    if (ncand_all == 0.0) break;
    if (sweep == maxsweeps) {    // left for the next step
      remaining = ncand_all;
      break;
    }
    last_sweeps = sweep + 1;
    if (ghosts) {
      comm_mode = COMM_KEYS;
      // with newton on, a pair with a ghost is held by one rank only: the
      // owners merge the keys of their ghosts first
      if (newton) fragment::reverse_comm(comm, this, KEY_SIZE);
      fragment::forward_comm(comm, this, KEY_SIZE);
    }
    change_id = ++stamp_counter;    // the changes of this sweep
    changed_atoms.clear();
    for (const int c : candidates) {
      const double t = event_time[c];
      const int i = contact_i[c], j = contact_j[c];
      const double ta = std::min(tag[i], tag[j]), tb = std::max(tag[i], tag[j]);
      if (key_is(i, t, ta, tb) && key_is(j, t, ta, tb)) collide(i, j, t, dt);
    }
    if (ghosts) {
      comm_mode = COMM_STATE;
      if (newton) fragment::reverse_comm(comm, this, STATE_SIZE);
      fragment::forward_comm(comm, this, STATE_SIZE);
    }
    // the next sweep: the candidates left and the contacts of changed atoms
    const bigint mark = ++stamp_counter;
    active.clear();
    for (const int c : candidates) {
      contact_stamp[c] = mark;
      active.push_back(c);
    }
    for (const int a : changed_atoms)
      for (int k = atom_first[a]; k < atom_first[a + 1]; k++) {
        const int c = atom_contacts[k];
        if (contact_stamp[c] == mark) continue;
        contact_stamp[c] = mark;
        active.push_back(c);
      }
  }
  if (remaining > 0.0) capped_steps++;
  total_sweeps += last_sweeps;
  total_count += step_count;
}

/* ----------------------------------------------------------------------
   keys: (time, tag, tag) of owners to their ghosts. State: the atoms
   changed in this sweep, a flag then x (with the image shift), v, tau.
------------------------------------------------------------------------- */

int FixHardcoreImpulse::pack_forward_comm(int n, int *list, double *buf, int pbc_flag, int *pbc)
{
  int m = 0;
  if (comm_mode == COMM_KEYS) {
    const bigint stamp = key_id;
    for (int k = 0; k < n; k++) {
      const int i = list[k];
      const double *key = minkey + KEY_SIZE * i;
      const bool valid = key_stamp[i] == stamp;
      buf[m++] = valid ? key[0] : INF;
      buf[m++] = valid ? key[1] : INF;
      buf[m++] = valid ? key[2] : INF;
    }
    return m;
  }
  double dx = 0.0, dy = 0.0, dz = 0.0;
  if (pbc_flag) {
    dx = pbc[0] * domain->xprd;
    dy = pbc[1] * domain->yprd;
    dz = pbc[2] * domain->zprd;
    if (domain->triclinic) {
      dx += pbc[5] * domain->xy + pbc[4] * domain->xz;
      dy += pbc[3] * domain->yz;
    }
  }
  double **x = atom->x;
  double **v = atom->v;
  for (int k = 0; k < n; k++) {
    const int i = list[k];
    if (!changed(i)) {
      buf[m++] = 0.0;
      continue;
    }
    buf[m++] = 1.0;
    buf[m++] = x[i][0] + dx;
    buf[m++] = x[i][1] + dy;
    buf[m++] = x[i][2] + dz;
    buf[m++] = v[i][0];
    buf[m++] = v[i][1];
    buf[m++] = v[i][2];
    buf[m++] = atom_tau(i);
  }
  return m;
}

/* ---------------------------------------------------------------------- */

void FixHardcoreImpulse::unpack_forward_comm(int n, int first, double *buf)
{
  int m = 0;
  const int last = first + n;
  if (comm_mode == COMM_KEYS) {
    for (int i = first; i < last; i++) {
      double *key = minkey + KEY_SIZE * i;
      key[0] = buf[m++];
      key[1] = buf[m++];
      key[2] = buf[m++];
      key_stamp[i] = key_id;
    }
    return;
  }
  double **x = atom->x;
  double **v = atom->v;
  for (int i = first; i < last; i++) {
    if (buf[m++] == 0.0) continue;
    x[i][0] = buf[m++];
    x[i][1] = buf[m++];
    x[i][2] = buf[m++];
    v[i][0] = buf[m++];
    v[i][1] = buf[m++];
    v[i][2] = buf[m++];
    tau[i] = buf[m++];
    tau_stamp[i] = step_id;
    mark_changed(i);
  }
}

/* ----------------------------------------------------------------------
   newton on: keys of ghosts to their owners (smallest wins); ghosts
   changed in this sweep to their owners, a flag then the position change,
   v, tau (each atom collides at most once per sweep, on one rank)
------------------------------------------------------------------------- */

int FixHardcoreImpulse::pack_reverse_comm(int n, int first, double *buf)
{
  int m = 0;
  const int last = first + n;
  if (comm_mode == COMM_KEYS) {
    const bigint stamp = key_id;
    for (int i = first; i < last; i++) {
      const double *key = minkey + KEY_SIZE * i;
      const bool valid = key_stamp[i] == stamp;
      buf[m++] = valid ? key[0] : INF;
      buf[m++] = valid ? key[1] : INF;
      buf[m++] = valid ? key[2] : INF;
    }
    return m;
  }
  double **v = atom->v;
  for (int i = first; i < last; i++) {
    if (!changed(i)) {
      buf[m++] = 0.0;
      continue;
    }
    buf[m++] = 1.0;
    buf[m++] = shift[3 * i];
    buf[m++] = shift[3 * i + 1];
    buf[m++] = shift[3 * i + 2];
    buf[m++] = v[i][0];
    buf[m++] = v[i][1];
    buf[m++] = v[i][2];
    buf[m++] = atom_tau(i);
  }
  return m;
}

/* ---------------------------------------------------------------------- */

void FixHardcoreImpulse::unpack_reverse_comm(int n, int *list, double *buf)
{
  int m = 0;
  if (comm_mode == COMM_KEYS) {
    for (int k = 0; k < n; k++) {
      merge_key(list[k], buf[m], buf[m + 1], buf[m + 2]);
      m += KEY_SIZE;
    }
    return;
  }
  double **x = atom->x;
  double **v = atom->v;
  for (int k = 0; k < n; k++) {
    const int i = list[k];
    if (buf[m++] == 0.0) continue;
    for (int d = 0; d < 3; d++) {
      shift[3 * i + d] = buf[m];
      x[i][d] += buf[m++];
    }
    v[i][0] = buf[m++];
    v[i][1] = buf[m++];
    v[i][2] = buf[m++];
    tau[i] = buf[m++];
    tau_stamp[i] = step_id;
    mark_changed(i);
    check_reach(i);
  }
}

/* ----------------------------------------------------------------------
   a local atom moved by a collision to more than contact_skin / 2 from
   where it was at the build of the contact list: the list may miss pairs
   its new path meets (ghosts are checked by their owners)
------------------------------------------------------------------------- */

void FixHardcoreImpulse::check_reach(int i)
{
  if (i >= atom->nlocal || overflow) return;
  const double *x = atom->x[i];
  const double *x0 = x_at_build.data() + 3 * i;
  const double half = 0.5 * pair->contact_skin;
  const double dx = x[0] - x0[0], dy = x[1] - x0[1], dz = x[2] - x0[2];
  if (!(dx * dx + dy * dy + dz * dz <= half * half)) overflow = 1;
}

/* ----------------------------------------------------------------------
   [1] collisions in the last step, [2] sweeps it took, [3] collisions so
   far, [4] steps that left collisions for the next one (maxsweeps
   reached), [5] kinetic energy removed by collisions so far, [6] pairs in
   the contact list, [7] builds of the contact list so far, [8] sweeps so
   far, [9] builds of them within a step, after collisions (all global;
   collective)
------------------------------------------------------------------------- */

double FixHardcoreImpulse::compute_vector(int n)
{
  if (n == 1) return last_sweeps;
  if (n == 3) return (double) capped_steps;
  if (n == 6) return (double) nbuilds;
  if (n == 7) return (double) total_sweeps;
  if (n == 8) return (double) nrebuilds_within;
  if (vector_step != update->ntimestep) {
    const double mine[3] = {step_count, total_count, total_dissipated};
    MPI_Allreduce(mine, vector_values, 3, MPI_DOUBLE, MPI_SUM, world);
    vector_step = update->ntimestep;
  }
  if (n == 0) return vector_values[0];
  if (n == 2) return vector_values[1];
  if (n == 4) return vector_values[2];
  double mine = contact_i.size(), all = mine;
  MPI_Allreduce(&mine, &all, 1, MPI_DOUBLE, MPI_SUM, world);
  return all;
}

/* ---------------------------------------------------------------------- */

double FixHardcoreImpulse::memory_usage()
{
  double bytes = (double) nmax * (sizeof(double) * (1 + KEY_SIZE + 3) + 3 * sizeof(bigint));
  bytes += (double) (contact_i.capacity() + contact_j.capacity()) * sizeof(int);
  bytes += (double) (event_time.capacity() + x_at_build.capacity()) * sizeof(double);
  return bytes;
}
