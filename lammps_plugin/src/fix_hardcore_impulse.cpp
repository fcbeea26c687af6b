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
#include "neighbor.h"
#include "pair_hardcore_impulse.h"
#include "update.h"
#include "utils.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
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
    Fix(lmp, narg, arg), pair(nullptr), built_ncalls(-1), built_nall(-1), build_step(0),
    horizon(0.0), built_dt(0.0), nmax(0),
    tau(nullptr), minkey(nullptr), tau_stamp(nullptr), key_stamp(nullptr),
    changed_stamp(nullptr), step_id(0), stamp_counter(0), key_id(-1), change_id(-1), comm_mode(COMM_KEYS), step_count(0.0),
    step_max(0.0), total_count(0.0), total_dissipated(0.0), last_sweeps(0), capped_steps(0),
    vector_step(-1), nbuilds(0), total_sweeps(0), nrescans(0), ncandidate_builds(0)
{
  if (narg != 3)
    error->all(FLERR, std::string("Illegal fix HARDCORE/IMPULSE command: takes no arguments"));
  vector_flag = 1;
  size_vector = NVECTOR;
  global_freq = 1;
  extvector = 0;
  comm_forward = STATE_SIZE;
  vector_values[0] = vector_values[1] = vector_values[2] = 0.0;
}

/* ---------------------------------------------------------------------- */

FixHardcoreImpulse::~FixHardcoreImpulse()
{
  memory->destroy(tau);
  memory->destroy(minkey);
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
  // after another pair_style has replaced hardcore/impulse the fix stays
  // behind and does nothing
  pair = force->pair ? dynamic_cast<PairHardcoreImpulse *>(force->pair_match("hardcore/impulse", 1))
                     : nullptr;
  if (!pair) return;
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

/* ----------------------------------------------------------------------
   the candidates for the set-up's diagnostics (LAMMPS has just built its
   lists, atoms may have moved between ranks); the contact list at the
   first step
------------------------------------------------------------------------- */

void FixHardcoreImpulse::setup_pre_force(int /*vflag*/)
{
  if (!pair) return;
  grow(atom->nmax);
  build_candidates();
  built_dt = -1.0;
}

/* ----------------------------------------------------------------------
   the candidate pairs for the pair style's diagnostics: false if they are
   not those of the atoms as they are now indexed
------------------------------------------------------------------------- */

bool FixHardcoreImpulse::candidates_current() const
{
  return neighbor->ncalls == built_ncalls && atom->nlocal + atom->nghost == built_nall;
}

/* ---------------------------------------------------------------------- */

void FixHardcoreImpulse::grow(int n)
{
  if (n <= nmax) return;
  const int old = nmax;
  nmax = n;
  memory->grow(tau, nmax, "hardcore/impulse:tau");
  memory->grow(minkey, KEY_SIZE * nmax, "hardcore/impulse:minkey");
  memory->grow(tau_stamp, nmax, "hardcore/impulse:tau_stamp");
  memory->grow(key_stamp, nmax, "hardcore/impulse:key_stamp");
  memory->grow(changed_stamp, nmax, "hardcore/impulse:changed_stamp");
  for (int i = old; i < nmax; i++) tau_stamp[i] = key_stamp[i] = changed_stamp[i] = -1;
}

/* ----------------------------------------------------------------------
   The contact list holds the candidate pairs (build_candidates below)
   that may come within d of each other before the list's horizon (8 to
   128 steps, horizon_steps()). Every atom has a reference line, x_ref + v_ref (t - t_ref), set when it was
   last looked at; a pair is left out if the two reference lines stay at
   least d + S apart (S the contact skin) from the start of its current
   path to the horizon. While each atom stays within S/3 of its line the
   pair cannot touch; an atom that leaves it (bond forces, a collision) is
   rescanned: its line restarts where it is, with its velocity, and its
   pairs are looked at again. The test is on the end of an atom's straight
   path within the step (its start was the previous end, tested then; the
   distance to a line is largest at one end) and, after a collision, on its
   new end. Lines follow
   flying fragments, so free flight costs nothing. At the horizon, and when
   LAMMPS rebuilds its list, the contact list is built anew (pairs that
   drifted apart leave it then). All of this is local to a rank.
------------------------------------------------------------------------- */

void FixHardcoreImpulse::build_contact_list(double dt)
{
  const int nall = atom->nlocal + atom->nghost;
  // times are counted from the end of this step
  build_step = update->ntimestep;
  horizon = horizon_steps(dt) * dt;
  ref.resize(REF_SIZE * nall);
  for (int a = 0; a < nall; a++) set_reference(a, 0.0);
  member.assign(cand_i.size(), 0);
  contacts.clear();
  event_time.clear();
  contact_stamp.clear();
  const int npairs = static_cast<int>(cand_i.size());
  for (int p = 0; p < npairs; p++) consider(p, cand_i[p], cand_j[p], dt);
  nbuilds++;
}

/* ----------------------------------------------------------------------
   Candidate pairs: every pair of a local atom with any atom (local or
   ghost) closer than d + the neighbour skin, found with a sparse cell
   list (cells of that size, sorted by cell, looked up in a hash table: the
   cost follows the atoms, not the shrink-wrapped box, which grows to
   metres as fragments fly apart; LAMMPS's binned lists grow with the box).
   Rebuilt whenever LAMMPS rebuilds its lists, which it does once an atom
   has moved half the skin: a pair left out cannot touch before then. A
   pair of a local and a ghost atom is held by both ranks, so that each
   rank sees every collision of its own atoms.
------------------------------------------------------------------------- */

void FixHardcoreImpulse::build_candidates()
{
  double **x = atom->x;
  const int *type = atom->type;
  const int nlocal = atom->nlocal;
  const int nall = nlocal + atom->nghost;
  const int ntypes = atom->ntypes;
  double dmax = 0.0;
  for (int i = 1; i <= ntypes; i++)
    for (int j = 1; j <= ntypes; j++) dmax = std::max(dmax, pair->d[i][j]);
  const double cut = dmax + neighbor->skin;
  sparse.find(x, nlocal, nall, cut, cand_i, cand_j);
  // the candidates of each atom
  fragment::pairs_by_atom(nall, cand_i, cand_j, nullptr, cand_first, cand_rows, fill);
  (void) type;
  built_ncalls = neighbor->ncalls;
  built_nall = nall;
  ncandidate_builds++;
}

/* ----------------------------------------------------------------------
   the horizon of the next contact list, in steps: long while fragments
   fly (pairs within them barely close, and lines stay valid), short in a
   hot, disordered body, where lines of neighbours closing at v cross the
   contact skin S within S / v and would all enter the list: S over the
   r.m.s. closing speed of the candidates, within [HORIZON_MIN,
   HORIZON_MAX] steps (the list's extent, not its outcome)
------------------------------------------------------------------------- */

int FixHardcoreImpulse::horizon_steps(double dt) const
{
  double **x = atom->x;
  double **v = atom->v;
  const int npairs = static_cast<int>(cand_i.size());
  double sum = 0.0;
  for (int p = 0; p < npairs; p++) {
    const int i = cand_i[p], j = cand_j[p];
    double rw = 0.0, rr = 0.0;
    for (int k = 0; k < 3; k++) {
      const double r = x[i][k] - x[j][k];
      rw += r * (v[i][k] - v[j][k]);
      rr += r * r;
    }
    if (rw < 0.0 && rr > 0.0) sum += rw * rw / rr;
  }
  const double skin = pair->contact_skin;
  if (!(sum > 0.0) || !(skin > 0.0) || !(dt > 0.0)) return HORIZON_MAX;
  const double closing = sqrt(sum / npairs);
  const double steps = skin / (closing * dt);
  if (!(steps < HORIZON_MAX)) return static_cast<int>(HORIZON_MAX);
  return std::max(static_cast<int>(HORIZON_MIN), static_cast<int>(steps));
}

/* ----------------------------------------------------------------------
   atom a's reference line from where it is now (the end of the step, at
   time `now` from the build), with its velocity
------------------------------------------------------------------------- */

void FixHardcoreImpulse::set_reference(int a, double now)
{
  double *r = ref.data() + REF_SIZE * a;
  const double *x = atom->x[a];
  const double *v = atom->v[a];
  // the line at the build's time zero: x - now v
  r[0] = x[0] - now * v[0];
  r[1] = x[1] - now * v[1];
  r[2] = x[2] - now * v[2];
  r[3] = v[0];
  r[4] = v[1];
  r[5] = v[2];
}

/* ----------------------------------------------------------------------
   add pair id (i, j) to the contact list if the reference lines of i and
   j come closer than d + S between the start of the pair's current path
   (max(tau_i, tau_j) in this step) and the horizon; true if added
------------------------------------------------------------------------- */

bool FixHardcoreImpulse::consider(int id, int i, int j, double dt)
{
  if (member[id]) return false;
  const int *type = atom->type;
  const double reach = pair->d[type[i]][type[j]] + std::max(pair->contact_skin, 0.0);
  const double now = (update->ntimestep - build_step) * dt;
  const double *ri = ref.data() + REF_SIZE * i;
  const double *rj = ref.data() + REF_SIZE * j;
  // relative line r(s) = R + s W, s = t - now
  const double wx = ri[3] - rj[3], wy = ri[4] - rj[4], wz = ri[5] - rj[5];
  const double rx = (ri[0] - rj[0]) + now * wx;
  const double ry = (ri[1] - rj[1]) + now * wy;
  const double rz = (ri[2] - rj[2]) + now * wz;
  const double lo = -(dt - std::max(atom_tau(i), atom_tau(j)));
  const double hi = std::max(horizon - now, 0.0);
  const double ww = wx * wx + wy * wy + wz * wz;
  double s = ww > 0.0 ? -(rx * wx + ry * wy + rz * wz) / ww : 0.0;
  s = std::min(std::max(s, lo), hi);
  const double cx = rx + s * wx, cy = ry + s * wy, cz = rz + s * wz;
  if (!(cx * cx + cy * cy + cz * cz < reach * reach)) return false;
  contacts.push_back({i, j});
  member[id] = static_cast<int>(contacts.size());    // contact index + 1
  event_time.push_back(-1.0);
  contact_stamp.push_back(-1);
  return true;
}

/* ----------------------------------------------------------------------
   restart atom a's reference line where it is now and look again at every
   pair of a; the contacts added go to `added` (if given)
------------------------------------------------------------------------- */

void FixHardcoreImpulse::rescan(int a, double dt, std::vector<int> *added)
{
  set_reference(a, (update->ntimestep - build_step) * dt);
  for (int k = cand_first[a]; k < cand_first[a + 1]; k++) {
    const int p = cand_rows[k];
    if (consider(p, cand_i[p], cand_j[p], dt) && added)
      added->push_back(static_cast<int>(contacts.size()) - 1);
  }
  nrescans++;
}

/* ----------------------------------------------------------------------
   whether atom a is farther than S/3 from its reference line at the end
   of its path (and, with back = dt, at its start)
------------------------------------------------------------------------- */

bool FixHardcoreImpulse::left_reference(int a, double back, double now) const
{
  const double *x = atom->x[a];
  const double *v = atom->v[a];
  const double *r = ref.data() + REF_SIZE * a;
  const double l2 = pair->contact_skin * pair->contact_skin / 9.0;
  const double ex = x[0] - r[0] - now * r[3];
  const double ey = x[1] - r[1] - now * r[4];
  const double ez = x[2] - r[2] - now * r[5];
  const double sx = ex - back * (v[0] - r[3]);
  const double sy = ey - back * (v[1] - r[4]);
  const double sz = ez - back * (v[2] - r[5]);
  return !(ex * ex + ey * ey + ez * ez <= l2) || !(sx * sx + sy * sy + sz * sz <= l2);
}

/* ----------------------------------------------------------------------
   at the start of a step's collisions: a new list after LAMMPS rebuilt
   its own or at the horizon, else the atoms that left their line
   rescanned
------------------------------------------------------------------------- */

void FixHardcoreImpulse::update_contact_list(double dt)
{
  const int nall = atom->nlocal + atom->nghost;
  const double now = (update->ntimestep - build_step) * dt;
  if (neighbor->ncalls != built_ncalls || nall != built_nall) build_candidates();
  else if (pair->contact_skin > 0.0 && now <= horizon * (1.0 - 1e-12) && dt == built_dt) {
    rescan_strays(dt, now);
    return;
  }
  built_dt = dt;
  build_contact_list(dt);
}

/* ----------------------------------------------------------------------
   the atoms that left their reference line, rescanned
------------------------------------------------------------------------- */

void FixHardcoreImpulse::rescan_strays(double dt, double now)
{
  const int nall = atom->nlocal + atom->nghost;
  // only the end of each path: its start is the end of the previous
  // step's, looked at then (and again after its collisions), and the
  // distance to a line is largest at one end of a straight path
  const double *__restrict xf = atom->x[0];
  const double *__restrict r = ref.data();
  const double l2 = pair->contact_skin * pair->contact_skin / 9.0;
  // blocks of atoms: a branch-free count first (vectorised), the rare
  // rescans after
  constexpr int BLOCK = 64;
  for (int first = 0; first < nall; first += BLOCK) {
    const int last = std::min(first + BLOCK, nall);
    int nfar = 0;
    for (int a = first; a < last; a++) {
      const double *ra = r + REF_SIZE * a;
      const double ex = xf[3 * a] - ra[0] - now * ra[3];
      const double ey = xf[3 * a + 1] - ra[1] - now * ra[4];
      const double ez = xf[3 * a + 2] - ra[2] - now * ra[5];
      nfar += ex * ex + ey * ey + ez * ez > l2;
    }
    if (nfar == 0) continue;
    for (int a = first; a < last; a++)
      if (left_reference(a, 0.0, now)) rescan(a, dt, nullptr);
  }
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
  // a pair with a ghost is held by the ranks of both atoms
  const double share = (a < atom->nlocal && b < atom->nlocal) ? 1.0 : 0.5;
  for (int k = 0; k < 3; k++) {
    const double p = impulse * n[k];
    const double dva = p / ma, dvb = -p / mb;
    v[a][k] += dva;
    v[b][k] += dvb;
    x[a][k] += rest * dva;
    x[b][k] += rest * dvb;
  }
  tau[a] = tau[b] = t;
  tau_stamp[a] = tau_stamp[b] = step_id;
  mark_changed(a);
  mark_changed(b);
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
  if (!pair) return;
  const double dt = update->dt;
  step_count = step_max = 0.0;
  last_sweeps = 0;
  grow(atom->nmax);
  step_id++;
  update_contact_list(dt);

  // ghosts need updates from their owners: on several ranks or with
  // periodic images (the same on all ranks)
  const bool ghosts = comm->nprocs > 1 || domain->xperiodic || domain->yperiodic ||
      domain->zperiodic;
  const tagint *tag = atom->tag;

  // sweep 0 looks at every contact; later sweeps at the candidates of the
  // previous one and at the contacts of atoms changed since
  active.resize(contacts.size());
  for (std::size_t c = 0; c < active.size(); c++) active[c] = c;
  const int maxsweeps = pair->maxsweeps;
  double remaining = 0.0;
  for (int sweep = 0; sweep <= maxsweeps; sweep++) {
    key_id = ++stamp_counter;
    candidates.clear();
    for (const int c : active) {
      const int i = contacts[c].i, j = contacts[c].j;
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
    const double ncand = candidates.size();
    double ncand_all = ncand;
    if (comm->nprocs > 1) MPI_Allreduce(&ncand, &ncand_all, 1, MPI_DOUBLE, MPI_SUM, world);
    if (ncand_all == 0.0) break;
    if (sweep == maxsweeps) {    // left for the next step
      remaining = ncand_all;
      break;
    }
    last_sweeps = sweep + 1;
    if (ghosts) {
      // every rank has all the candidates of its own atoms: their keys are
      // complete, the ghosts get them from their owners
      comm_mode = COMM_KEYS;
      fragment::forward_comm(comm, this, KEY_SIZE);
    }
    change_id = ++stamp_counter;    // the changes of this sweep
    changed_atoms.clear();
    for (const int c : candidates) {
      const double t = event_time[c];
      const int i = contacts[c].i, j = contacts[c].j;
      const double ta = std::min(tag[i], tag[j]), tb = std::max(tag[i], tag[j]);
      if (key_is(i, t, ta, tb) && key_is(j, t, ta, tb)) collide(i, j, t, dt);
    }
    if (ghosts) {
      comm_mode = COMM_STATE;
      fragment::forward_comm(comm, this, STATE_SIZE);
    }
    // the next sweep: the candidates left, the contacts of changed atoms,
    // and the pairs a changed atom's new path may reach
    const bigint mark = ++stamp_counter;
    active.clear();
    for (const int c : candidates) {
      contact_stamp[c] = mark;
      active.push_back(c);
    }
    added.clear();
    const double now = (update->ntimestep - build_step) * dt;
    for (const int a : changed_atoms)
      if (left_reference(a, 0.0, now)) rescan(a, dt, &added);
    for (const int c : added) {
      contact_stamp[c] = mark;
      active.push_back(c);
    }
    for (const int a : changed_atoms) add_contacts_of(a, mark);
  }
  if (remaining > 0.0) capped_steps++;
  total_sweeps += last_sweeps;
  total_count += step_count;
}

/* ----------------------------------------------------------------------
   the contacts of atom a into the next sweep's active set (once)
------------------------------------------------------------------------- */

void FixHardcoreImpulse::add_contacts_of(int a, bigint mark)
{
  // the contact index of a candidate pair is member - 1
  for (int k = cand_first[a]; k < cand_first[a + 1]; k++) push_active(member[cand_rows[k]], mark);
}

void FixHardcoreImpulse::push_active(int m, bigint mark)
{
  if (m <= 0) return;
  const int c = m - 1;
  if (contact_stamp[c] == mark) return;
  contact_stamp[c] = mark;
  active.push_back(c);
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
   [1] collisions in the last step, [2] sweeps it took, [3] collisions so
   far, [4] steps that left collisions for the next one (maxsweeps
   reached), [5] kinetic energy removed by collisions so far, [6] pairs in
   the contact list, [7] builds of the contact list so far, [8] sweeps so
   far, [9] atoms rescanned for the contact list so far (this rank's: it is
   a cost, not a result)
------------------------------------------------------------------------- */

double FixHardcoreImpulse::compute_vector(int n)
{
  if (n == 1) return last_sweeps;
  if (n == 3) return (double) capped_steps;
  if (n == 6) return (double) nbuilds;
  if (n == 7) return (double) total_sweeps;
  if (n == 8) return (double) nrescans;
  if (vector_step != update->ntimestep) {
    const double mine[3] = {step_count, total_count, total_dissipated};
    MPI_Allreduce(mine, vector_values, 3, MPI_DOUBLE, MPI_SUM, world);
    vector_step = update->ntimestep;
  }
  if (n == 0) return vector_values[0];
  if (n == 2) return vector_values[1];
  if (n == 4) return vector_values[2];
  double mine = contacts.size(), all = mine;
  MPI_Allreduce(&mine, &all, 1, MPI_DOUBLE, MPI_SUM, world);
  return all;
}

/* ---------------------------------------------------------------------- */

double FixHardcoreImpulse::memory_usage()
{
  double bytes = (double) nmax * (sizeof(double) * (1 + KEY_SIZE) + 3 * sizeof(bigint));
  bytes += (double) contacts.capacity() * sizeof(Contact);
  bytes += (double) (event_time.capacity() + ref.capacity()) * sizeof(double);
  bytes += (double) contact_stamp.capacity() * sizeof(bigint);
  bytes += (double) (cand_i.capacity() + cand_j.capacity() + cand_first.capacity() +
                     cand_rows.capacity() + member.capacity() + fill.capacity()) * sizeof(int);
  bytes += sparse.memory_usage();
  return bytes;
}
