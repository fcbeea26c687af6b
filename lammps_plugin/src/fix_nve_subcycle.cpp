/* ----------------------------------------------------------------------
   Fragmentation styles for LAMMPS: fix nve/subcycle.

   Velocity Verlet at the step of the bonds, with the stiff contacts of
   pair_style hardcore/inelastic integrated in N substeps of dt/N by the
   elements that touch, and only by them (multiple time stepping, the
   bond forces as kicks at the step's ends):

     v += dt/2 f_bond/m                                  (every element)
     the elements that touch within the step, N times:
       v += h/2 f_contact/m;  x += h v;  f_contact(x, v);  v += h/2 f_contact/m
     every other element: x += dt v                       (free flight)
     ... bond forces at the new positions ...
     v += dt/2 f_bond/m                                  (every element)

   An element takes part in the substeps if a pair of LAMMPS's list it
   belongs to comes within its contact distance d on straight paths over
   the step (at the start, after the first kick); one that an element of
   the substeps reaches during them joins them at that substep, from
   where its straight path has taken it. An element outside the substeps
   feels no contact force, so its straight path is exact. Momentum is
   conserved exactly: every contact force acts on both elements of a pair.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#include "fix_nve_subcycle.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "lammps_compat.h"
#include "fragment_format.h"
#include "memory.h"
#include "modify.h"
#include "neighbor.h"
#include "pair_hardcore_inelastic.h"
#include "update.h"
#include "utils.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>

using namespace LAMMPS_NS;
using namespace FixConst;

namespace {
// squared closest distance over 0 <= s <= s_max of atoms i and j flying
// straight from where they are at their velocities
double closest_sq(double **x, double **v, int i, int j, double s_max)
{
  double r[3], w[3];
  for (int c = 0; c < 3; c++) {
    r[c] = x[i][c] - x[j][c];
    w[c] = v[i][c] - v[j][c];
  }
  const double ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
  double s = ww > 0.0 ? -(r[0] * w[0] + r[1] * w[1] + r[2] * w[2]) / ww : 0.0;
  s = std::min(std::max(s, 0.0), s_max);
  double dsq = 0.0;
  for (int c = 0; c < 3; c++) dsq += (r[c] + s * w[c]) * (r[c] + s * w[c]);
  return dsq;
}
}    // namespace

/* ---------------------------------------------------------------------- */

FixNVESubcycle::FixNVESubcycle(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), nsub(1), dtv(0.0), dtf(0.0), last_hf(0.0), pair(nullptr), adj_ncalls(-1), adj_nall(-1),
    near_skin(0.0), near_step(-1), near_horizon(HORIZON), near_dt(0.0),
    nmax(0),
    x_start(nullptr), active_stamp(nullptr), expanded_stamp(nullptr), stamp(0), last_active(0.0),
    last_pairs(0.0), total_atom_substeps(0.0), total_steps(0.0), near_builds(0.0)
{
  if (narg != 4)
    error->all(FLERR, std::string("Illegal fix nve/subcycle command: fix ID all nve/subcycle N"));
  nsub = utils::inumeric(FLERR, arg[3], false, lmp);
  if (nsub < 1)
    error->all(FLERR, "fix nve/subcycle: N = " + std::to_string(nsub) + " must be >= 1");
  if (igroup != 0)
    error->all(FLERR, std::string("fix nve/subcycle must be for group all: every element "
                                  "takes part in the contacts"));
  dynamic_group_allow = 0;
  time_integrate = 1;
  vector_flag = 1;
  size_vector = NVECTOR;
  global_freq = 1;
  extvector = 0;
  comm_forward = COMM_SIZE;
  create_attribute = 1;    // set_arrays(): an atom created later has no contact force
  maxexchange = 3;
  f_contact = nullptr;
  fc_nmax = 0;
  FixNVESubcycle::grow_arrays(atom->nmax);
  atom->add_callback(Atom::GROW);
}

/* ---------------------------------------------------------------------- */

FixNVESubcycle::~FixNVESubcycle()
{
  atom->delete_callback(id, Atom::GROW);
  memory->destroy(x_start);
  memory->destroy(f_contact);
  memory->destroy(active_stamp);
  memory->destroy(expanded_stamp);
}

/* ---------------------------------------------------------------------- */

int FixNVESubcycle::setmask()
{
  return INITIAL_INTEGRATE | FINAL_INTEGRATE;
}

/* ---------------------------------------------------------------------- */

void FixNVESubcycle::init()
{
  pair = force->pair ? dynamic_cast<PairHardcoreInelastic *>(force->pair_match("hardcore/inelastic", 1))
                     : nullptr;
  if (!pair)
    error->all(FLERR, std::string("fix nve/subcycle needs pair_style hardcore/inelastic: it "
                                  "integrates that style's contacts"));
  if (force->pair != pair)
    error->all(FLERR, std::string("fix nve/subcycle needs pair_style hardcore/inelastic on its "
                                  "own (not a sub-style of pair_style hybrid)"));
  int nfixes = 0;
  for (int k = 0; k < modify->nfix; k++)
    if (utils::strmatch(modify->fix[k]->style, "^nve/subcycle$")) nfixes++;
  if (nfixes > 1) error->all(FLERR, std::string("fix nve/subcycle: only one may be defined"));
  // the candidate pairs hold while no atom has moved half the skin since
  // LAMMPS rebuilt its lists: that check must run at every step
  if (neighbor->every != 1 || neighbor->delay != 0 || !neighbor->dist_check)
    error->all(FLERR, std::string("fix nve/subcycle needs neigh_modify every 1 delay 0 check yes "
                                  "(its candidate pairs hold only while LAMMPS checks every step)"));
  if (pair->get_substeps() != nsub)
    error->all(FLERR, std::string("fix nve/subcycle: pair_style hardcore/inelastic was set up "
                                  "for another number of substeps (two fixes nve/subcycle?)"));
  if (utils::strmatch(update->integrate_style, "^respa"))
    error->all(FLERR, std::string("fix nve/subcycle does not support run_style respa: it is a "
                                  "multiple-time-step integrator of its own"));
  if (domain->xperiodic || domain->yperiodic || domain->zperiodic)
    error->all(FLERR, std::string("fix nve/subcycle needs a non-periodic box: the substeps do "
                                  "not update periodic images"));
  reset_dt();
  adj_ncalls = -1;
  near_step = -1;
  // pairs whose lines stay d + near_skin apart are not looked at: half
  // the gap between bonded neighbours at rest and their contact, so that
  // those stay out (the pair style's contact skin)
  near_skin = pair->get_contact_skin();
}

/* ---------------------------------------------------------------------- */

void FixNVESubcycle::reset_dt()
{
  dtv = update->dt;
  dtf = 0.5 * update->dt * force->ftm2v;
}

/* ---------------------------------------------------------------------- */

void FixNVESubcycle::grow(int n)
{
  if (n <= nmax) return;
  const int old = nmax;
  nmax = n;
  memory->grow(x_start, nmax, 3, "nve/subcycle:x_start");
  memory->grow(active_stamp, nmax, "nve/subcycle:active_stamp");
  memory->grow(expanded_stamp, nmax, "nve/subcycle:expanded_stamp");
  for (int i = old; i < nmax; i++) active_stamp[i] = expanded_stamp[i] = -1;
}

/* ----------------------------------------------------------------------
   the contact force per atom moves with its atom (sorting, exchange)
------------------------------------------------------------------------- */

void FixNVESubcycle::grow_arrays(int n)
{
  memory->grow(f_contact, n, 3, "nve/subcycle:f_contact");
  // atoms created later (create_atoms) start without a contact force
  for (int i = fc_nmax; i < n; i++) f_contact[i][0] = f_contact[i][1] = f_contact[i][2] = 0.0;
  fc_nmax = std::max(fc_nmax, n);
}

void FixNVESubcycle::copy_arrays(int i, int j, int /*delflag*/)
{
  f_contact[j][0] = f_contact[i][0];
  f_contact[j][1] = f_contact[i][1];
  f_contact[j][2] = f_contact[i][2];
}

void FixNVESubcycle::set_arrays(int i)
{
  f_contact[i][0] = f_contact[i][1] = f_contact[i][2] = 0.0;
}

int FixNVESubcycle::pack_exchange(int i, double *buf)
{
  buf[0] = f_contact[i][0];
  buf[1] = f_contact[i][1];
  buf[2] = f_contact[i][2];
  return 3;
}

int FixNVESubcycle::unpack_exchange(int nlocal, double *buf)
{
  f_contact[nlocal][0] = buf[0];
  f_contact[nlocal][1] = buf[1];
  f_contact[nlocal][2] = buf[2];
  return 3;
}

/* ----------------------------------------------------------------------
   the contact forces at the start of a run, from the positions and
   velocities as they are (LAMMPS computes the other forces so)
------------------------------------------------------------------------- */

void FixNVESubcycle::setup(int /*vflag*/)
{
  grow(atom->nmax);
  build_adjacency();
  build_near(0.0);
  stamp++;
  exchange_ghosts();    // the ghosts' velocities as their owners have them
  active.clear();
  touching.clear();
  const int nall = atom->nlocal + atom->nghost;
  if (nall > 0) std::memcpy(x_start[0], atom->x[0], 3 * sizeof(double) * nall);
  for (int a = 0; a < nall; a++) f_contact[a][0] = f_contact[a][1] = f_contact[a][2] = 0.0;
  // every pair: contact_forces() makes the atoms of those in contact active
  for (std::size_t p = 0; p < pair_i.size(); p++) {
    pair_stamp[p] = stamp;
    touching.push_back(static_cast<int>(p));
  }
  contact_forces(0.0);
  stamp++;           // nothing stays active
  near_step = -1;    // lines from the first step's velocities
}

/* ----------------------------------------------------------------------
   the candidate pairs, and each atom's (both ways)
------------------------------------------------------------------------- */

void FixNVESubcycle::build_adjacency()
{
  const int nall = atom->nlocal + atom->nghost;
  double **cutsq = pair->cutsq;
  double dsq = 0.0;
  for (int i = 1; i <= atom->ntypes; i++)
    for (int j = 1; j <= atom->ntypes; j++) dsq = std::max(dsq, cutsq[i][j]);
  sparse.find(atom->x, atom->nlocal, nall, sqrt(dsq) + neighbor->skin, pair_i, pair_j);
  fragment::pairs_by_atom(nall, pair_i, pair_j, nullptr, adj_first, adj_other, fill);
  const int npairs = static_cast<int>(pair_i.size());
  pair_stamp.assign(npairs, -1);
  adj_ncalls = neighbor->ncalls;
  adj_nall = nall;
}

/* ---------------------------------------------------------------------- */

void FixNVESubcycle::candidate_pairs(const std::vector<int> *&pi, const std::vector<int> *&pj)
{
  if (neighbor->ncalls != adj_ncalls || atom->nlocal + atom->nghost != adj_nall) {
    grow(atom->nmax);
    build_adjacency();
    near_step = -1;
  }
  pi = &pair_i;
  pj = &pair_j;
}

/* ----------------------------------------------------------------------
   the near pairs from reference lines that start where the atoms are, at
   the start of this step (time `now` since the last build is 0 again):
   a pair is near if the lines come within d + near_skin before the
   horizon. While every atom stays within near_skin/2 of its line, a pair
   that is not near cannot touch. Without a skin every pair is near.
------------------------------------------------------------------------- */

void FixNVESubcycle::build_near(double /*now*/)
{
  double **x = atom->x;
  double **v = atom->v;
  const int *type = atom->type;
  double **cutsq = pair->cutsq;
  const int nall = atom->nlocal + atom->nghost;
  const int npairs = static_cast<int>(pair_i.size());
  const double horizon = near_horizon * dtv;
  ref.resize(6 * static_cast<std::size_t>(nall));
  for (int a = 0; a < nall; a++)
    for (int c = 0; c < 3; c++) {
      ref[6 * a + c] = x[a][c];
      ref[6 * a + 3 + c] = v[a][c];
    }
  near_pairs.clear();
  for (int p = 0; p < npairs; p++) {
    const int i = pair_i[p], j = pair_j[p];
    if (near_skin > 0.0) {
      const double reach = sqrt(cutsq[type[i]][type[j]]) + near_skin;
      if (closest_sq(x, v, i, j, horizon) >= reach * reach) continue;
    }
    near_pairs.push_back(p);
  }
  fragment::pairs_by_atom(nall, pair_i, pair_j, &near_pairs, near_first, near_other, fill);
  near_step = update->ntimestep;
  near_builds += 1.0;
}

/* ----------------------------------------------------------------------
   squared distance of atom a at time t of the step (on the path it has
   now: x + (t - tx) v, tx = the time x is at) from its reference line;
   `now`: the step's start, from the build
------------------------------------------------------------------------- */

double FixNVESubcycle::deviation_sq(int a, double t, double now) const
{
  double **x = atom->x;
  double **v = atom->v;
  const double *r = ref.data() + 6 * a;
  const double tx = active_stamp[a] == stamp ? t : 0.0;    // active: x is at t already
  double e = 0.0;
  for (int c = 0; c < 3; c++) {
    const double dev = (x[a][c] + (t - tx) * v[a][c]) - (r[c] + (now + t) * r[3 + c]);
    e += dev * dev;
  }
  return e;
}

/* ----------------------------------------------------------------------
   whether the near pairs hold for this step: within the horizon, and
   every atom within near_skin/2 of its line at both ends of its straight
   path over the step (the distance to a line is largest at an end)
------------------------------------------------------------------------- */

bool FixNVESubcycle::near_current(double now) const
{
  if (near_step < 0) return false;
  if (near_skin <= 0.0) return true;
  if (now + dtv > near_horizon * dtv * (1.0 + 1e-12)) return false;
  const int nall = atom->nlocal + atom->nghost;
  if (nall == 0) return true;
  const double limit = 0.25 * near_skin * near_skin;
  // no atom is active yet: each is at the start of its straight path;
  // counting (not a break) keeps the loop free of branches
  const double *__restrict xf = atom->x[0];
  const double *__restrict vf = atom->v[0];
  const double *__restrict r = ref.data();
  int far = 0;
  for (int a = 0; a < nall; a++) {
    double e0 = 0.0, e1 = 0.0;
    for (int c = 0; c < 3; c++) {
      const double start = xf[3 * a + c] - (r[6 * a + c] + now * r[6 * a + 3 + c]);
      const double end = start + dtv * (vf[3 * a + c] - r[6 * a + 3 + c]);
      e0 += start * start;
      e1 += end * end;
    }
    far += (e0 > limit) | (e1 > limit);
  }
  return far == 0;
}

/* ----------------------------------------------------------------------
   atom a has strayed from its line within the substeps: every pair of it
   in LAMMPS's list is looked at from now on
------------------------------------------------------------------------- */

void FixNVESubcycle::expand(int a)
{
  if (expanded_stamp[a] == stamp) return;
  expanded_stamp[a] = stamp;
  for (int k = adj_first[a]; k < adj_first[a + 1]; k++) {
    const int p = adj_other[k];
    if (pair_stamp[p] == stamp) continue;
    pair_stamp[p] = stamp;
    touching.push_back(p);
  }
}

/* ----------------------------------------------------------------------
   atom a joins the substeps at time t of the step, where its straight
   path has taken it; its pairs are looked at from then on. zero_force:
   its contact force is being summed anew (in contact_forces()); at the
   start of a step it keeps the one of the last substep
------------------------------------------------------------------------- */

void FixNVESubcycle::activate(int a, double t, bool zero_force)
{
  if (active_stamp[a] == stamp) return;
  double **x = atom->x;
  double **v = atom->v;
  for (int k = 0; k < 3; k++) {
    x[a][k] = x_start[a][k] + t * v[a][k];
    if (zero_force) f_contact[a][k] = 0.0;
  }
  mark_active(a);
}

/* ----------------------------------------------------------------------
   atom a is in the substeps from now on (where it is: its own position,
   or that its owner sent for a ghost); its near pairs are looked at
------------------------------------------------------------------------- */

void FixNVESubcycle::mark_active(int a)
{
  active_stamp[a] = stamp;
  active.push_back(a);
  for (int k = near_first[a]; k < near_first[a + 1]; k++) {
    const int p = near_other[k];
    if (pair_stamp[p] == stamp) continue;
    pair_stamp[p] = stamp;
    touching.push_back(p);
  }
}

/* ----------------------------------------------------------------------
   ghosts: positions, velocities and whether in the substeps, from their
   owners (after the first kick, and after each substep's drift)
------------------------------------------------------------------------- */

void FixNVESubcycle::exchange_ghosts()
{
  if (comm->nprocs > 1) fragment::forward_comm(comm, this, COMM_SIZE);
}

int FixNVESubcycle::pack_forward_comm(int n, int *list, double *buf, int /*pbc_flag*/, int * /*pbc*/)
{
  double **x = atom->x;
  double **v = atom->v;
  int m = 0;
  for (int k = 0; k < n; k++) {
    const int i = list[k];
    buf[m++] = x[i][0];
    buf[m++] = x[i][1];
    buf[m++] = x[i][2];
    buf[m++] = v[i][0];
    buf[m++] = v[i][1];
    buf[m++] = v[i][2];
    buf[m++] = active_stamp[i] == stamp ? 1.0 : 0.0;
  }
  return m;
}

void FixNVESubcycle::unpack_forward_comm(int n, int first, double *buf)
{
  double **x = atom->x;
  double **v = atom->v;
  int m = 0;
  for (int i = first; i < first + n; i++) {
    x[i][0] = buf[m++];
    x[i][1] = buf[m++];
    x[i][2] = buf[m++];
    v[i][0] = buf[m++];
    v[i][1] = buf[m++];
    v[i][2] = buf[m++];
    const bool owner_active = buf[m++] != 0.0;
    if (owner_active && active_stamp[i] != stamp) mark_active(i);
    else if (!owner_active && active_stamp[i] == stamp)
      error->one(FLERR, "fix nve/subcycle: atom " + std::to_string(atom->tag[i]) +
                            " is in the substeps here but not on its owner (a contact the "
                            "ranks decided differently; please report)");
  }
}

/* ----------------------------------------------------------------------
   contact forces at time t of the step on the active atoms; an atom not
   yet active that is found in contact joins them first
------------------------------------------------------------------------- */

void FixNVESubcycle::contact_forces(double t)
{
  double **x = atom->x;
  double **v = atom->v;
  const int *type = atom->type;
  double **cutsq = pair->cutsq;
  for (const int a : active) f_contact[a][0] = f_contact[a][1] = f_contact[a][2] = 0.0;
  // `touching` grows while it is read when atoms join
  for (std::size_t k = 0; k < touching.size(); k++) {
    const int p = touching[k];
    const int i = pair_i[p], j = pair_j[p];
    const double ti = active_stamp[i] == stamp ? 0.0 : t;
    const double tj = active_stamp[j] == stamp ? 0.0 : t;
    double del[3];
    for (int c = 0; c < 3; c++) del[c] = (x[i][c] + ti * v[i][c]) - (x[j][c] + tj * v[j][c]);
    const double rsq = del[0] * del[0] + del[1] * del[1] + del[2] * del[2];
    if (rsq >= cutsq[type[i]][type[j]]) continue;
    activate(i, t, true);
    activate(j, t, true);
    double energy;
    const double fpair = pair->contact_fpair(i, j, rsq, del, v[i], v[j], energy);
    for (int c = 0; c < 3; c++) {
      f_contact[i][c] += del[c] * fpair;
      f_contact[j][c] -= del[c] * fpair;
    }
  }
}

/* ---------------------------------------------------------------------- */

void FixNVESubcycle::initial_integrate(int /*vflag*/)
{
  double **x = atom->x;
  double **v = atom->v;
  double **f = atom->f;
  const double *rmass = atom->rmass;
  const double *mass = atom->mass;
  const int *type = atom->type;
  const int nlocal = atom->nlocal;
  const int nall = nlocal + atom->nghost;

  for (int i = 0; i < nlocal; i++) {
    const double dtfm = dtf / (rmass ? rmass[i] : mass[type[i]]);
    v[i][0] += dtfm * f[i][0];
    v[i][1] += dtfm * f[i][1];
    v[i][2] += dtfm * f[i][2];
  }

  grow(atom->nmax);
  if (neighbor->ncalls != adj_ncalls || nall != adj_nall) {
    build_adjacency();
    near_step = -1;
  }
  stamp++;
  active.clear();
  touching.clear();
  // the ghosts' kicked velocities: a pair with a ghost is looked at by
  // both ranks, which must see the same paths
  exchange_ghosts();
  if (nall > 0) std::memcpy(x_start[0], x[0], 3 * sizeof(double) * nall);
  if (dtv != near_dt) near_step = -1;
  double now = near_step < 0 ? 0.0 : (update->ntimestep - near_step) * dtv;
  if (!near_current(now)) {
    build_near(now);
    near_dt = dtv;
    now = 0.0;
  }

  // the near pairs whose straight paths come within d over the step
  double **cutsq = pair->cutsq;
  for (const int p : near_pairs) {
    const int i = pair_i[p], j = pair_j[p];
    const double dsq = closest_sq(x, v, i, j, nsub * (dtv / nsub));    // to the last substep's time
    // a margin over round-off: a pair the substeps would find in contact on
    // straight paths is in them from the start, on every rank that holds it
    if (dsq >= cutsq[type[i]][type[j]] * (1.0 + START_MARGIN)) continue;
    activate(i, 0.0, false);
    activate(j, 0.0, false);
  }

  // substeps wherever a rank has atoms in them: its neighbours exchange
  // ghosts with it at every substep
  int any = active.empty() ? 0 : 1;
  if (comm->nprocs > 1) {
    int mine = any;
    MPI_Allreduce(&mine, &any, 1, MPI_INT, MPI_MAX, world);
  }
  if (any) {
    // the contact forces of the last substep carry over (an atom newly
    // active starts without: it touched nothing at the end of the last step)
    const double h = dtv / nsub;
    const double hf = 0.5 * h * force->ftm2v;
    for (int n = 1; n <= nsub; n++) {
      for (const int a : active) {
        if (a >= nlocal) continue;    // a ghost moves with its owner
        const double hfm = hf / (rmass ? rmass[a] : mass[type[a]]);
        for (int c = 0; c < 3; c++) {
          v[a][c] += hfm * f_contact[a][c];
          x[a][c] += h * v[a][c];
        }
      }
      exchange_ghosts();
      // an atom the contacts took off its line: all its pairs from now on
      if (near_skin > 0.0) {
        const double limit = 0.25 * near_skin * near_skin;
        for (std::size_t k = 0; k < active.size(); k++) {
          const int a = active[k];
          if (expanded_stamp[a] != stamp && deviation_sq(a, n * h, now) > limit) expand(a);
        }
      }
      contact_forces(n * h);
      // the last substep's second kick waits for final_integrate(): the
      // bonds' dashpots see the half-step velocity, as with fix nve
      if (n == nsub) break;
      for (const int a : active) {
        if (a >= nlocal) continue;
        const double hfm = hf / (rmass ? rmass[a] : mass[type[a]]);
        for (int c = 0; c < 3; c++) v[a][c] += hfm * f_contact[a][c];
      }
    }
  }
  last_hf = any ? 0.5 * (dtv / nsub) * force->ftm2v : 0.0;

  for (int i = 0; i < nlocal; i++) {
    if (active_stamp[i] == stamp) continue;
    x[i][0] += dtv * v[i][0];
    x[i][1] += dtv * v[i][1];
    x[i][2] += dtv * v[i][2];
    // outside the substeps an atom touches nothing: no carried force
    f_contact[i][0] = f_contact[i][1] = f_contact[i][2] = 0.0;
  }
  last_active = static_cast<double>(std::count_if(active.begin(), active.end(),
                                                  [nlocal](int a) { return a < nlocal; }));
  last_pairs = static_cast<double>(touching.size());
  total_atom_substeps += last_active * nsub;
  total_steps += 1.0;
}

/* ---------------------------------------------------------------------- */

void FixNVESubcycle::final_integrate()
{
  double **v = atom->v;
  double **f = atom->f;
  const double *rmass = atom->rmass;
  const double *mass = atom->mass;
  const int *type = atom->type;
  const int nlocal = atom->nlocal;
  // the second kick of the last substep: every element not in the
  // substeps has no contact force (it touched nothing at the step's end),
  // and atoms may have been sorted since initial_integrate()
  if (last_hf > 0.0)
    for (int a = 0; a < nlocal; a++) {
      const double hfm = last_hf / (rmass ? rmass[a] : mass[type[a]]);
      for (int c = 0; c < 3; c++) v[a][c] += hfm * f_contact[a][c];
    }
  for (int i = 0; i < nlocal; i++) {
    const double dtfm = dtf / (rmass ? rmass[i] : mass[type[i]]);
    v[i][0] += dtfm * f[i][0];
    v[i][1] += dtfm * f[i][1];
    v[i][2] += dtfm * f[i][2];
  }
}

/* ----------------------------------------------------------------------
   1: atoms in the substeps in the last step, 2: pairs looked at in them,
   3: atom-substeps so far (the substeps' work), 4: substeps per step,
   5: builds of the near pairs so far (this rank's)
------------------------------------------------------------------------- */

double FixNVESubcycle::compute_vector(int n)
{
  // 1-3 summed over ranks (collective: every rank asks, as thermo does);
  // a pair with a ghost is looked at by both ranks
  const double mine[3] = {last_active, last_pairs, total_atom_substeps};
  if (n <= 2) {
    double all = mine[n];
    if (comm->nprocs > 1) MPI_Allreduce(&mine[n], &all, 1, MPI_DOUBLE, MPI_SUM, world);
    return all;
  }
  if (n == 3) return nsub;
  if (n == 4) return near_builds;
  return 0.0;
}

/* ---------------------------------------------------------------------- */

void *FixNVESubcycle::extract(const char *name, int &dim)
{
  dim = 0;
  if (strcmp(name, "substeps") == 0) return &nsub;
  return nullptr;
}

/* ---------------------------------------------------------------------- */

double FixNVESubcycle::memory_usage()
{
  double bytes = static_cast<double>(fc_nmax) * 3 * sizeof(double);
  bytes += static_cast<double>(nmax) * (3 * sizeof(double) + 2 * sizeof(bigint));
  bytes += static_cast<double>(adj_other.capacity() + adj_first.capacity() + pair_i.capacity() +
                               pair_j.capacity() + near_pairs.capacity() + near_first.capacity() +
                               near_other.capacity() + active.capacity() + touching.capacity() +
                               fill.capacity()) *
      sizeof(int);
  bytes += static_cast<double>(pair_stamp.capacity()) * sizeof(bigint);
  bytes += static_cast<double>(ref.capacity()) * sizeof(double);
  bytes += sparse.memory_usage();
  return bytes;
}
