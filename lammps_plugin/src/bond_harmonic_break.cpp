/* ----------------------------------------------------------------------
   Fragmentation styles for LAMMPS: bond_style harmonic/break.

   A harmonic spring that breaks for good the first time its length exceeds
   a breakup length, with a dashpot along the bond and neighbour weakening:
   every break multiplies the breakup length of the bonds that share an
   element with the broken one by a factor f. Every break is written once
   to a record file, by the internal fix (fix_harmonic_break.cpp).
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#include "bond_harmonic_break.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "fragment_format.h"
#include "fix_harmonic_break.h"
#include "force.h"
#include "lammps_compat.h"
#include "memory.h"
#include "modify.h"
#include "neighbor.h"
#include "update.h"
#include "utils.h"

#include <algorithm>
#include <cmath>
#include <cstring>

using namespace LAMMPS_NS;
using fragment::num;

const char *const BondHarmonicBreak::COUNT_FIX_ID = "HARMONIC_BREAK_COUNT";
const char *const BondHarmonicBreak::COUNT_NAME = "harmonic_break_count";
const char *const BondHarmonicBreak::FRESH_NAME = "harmonic_break_fresh";
const char *const BondHarmonicBreak::STATE_FIX_ID = "HARMONIC_BREAK";

namespace {
// step, time, id1, id2, midpoint x, y, z, length
constexpr int RECORD_SIZE = FixHarmonicBreak::RECORD_SIZE;
// weaken^n is tabulated up to this n
constexpr int MAXPOWER = 32;
}    // namespace

/* ---------------------------------------------------------------------- */

BondHarmonicBreak::BondHarmonicBreak(LAMMPS *lmp) :
    Bond(lmp), k(nullptr), r0(nullptr), rbreak(nullptr), tau(nullptr), weaken(nullptr),
    damp_rate(nullptr), damp_coeff(nullptr), weaken_power(nullptr), damping_any(0),
    weakening_any(0), weakening_live(0), uniform_mass(0),
    record_append(false), record_pending(false), fix_state(nullptr), count_index(-1),
    fresh_index(-1), count(nullptr), fresh(nullptr), fresh_step(-1), restart_time(0.0),
    restart_step(-1), nbroken_total(0)
{
  writedata = 1;
}

/* ---------------------------------------------------------------------- */

BondHarmonicBreak::~BondHarmonicBreak()
{
  if (allocated) {
    memory->destroy(setflag);
    memory->destroy(k);
    memory->destroy(r0);
    memory->destroy(rbreak);
    memory->destroy(tau);
    memory->destroy(weaken);
    memory->destroy(damp_rate);
    memory->destroy(damp_coeff);
    memory->destroy(weaken_power);
  }
}

/* ----------------------------------------------------------------------
   forces of all bonds; breaks are applied at the end of the step
------------------------------------------------------------------------- */

void BondHarmonicBreak::compute(int eflag, int vflag)
{
  ev_init(eflag, vflag);
  breaks.clear();
  break_atoms.clear();
  // until the first break (or counts read from a file) weakening changes
  // nothing: the plain loop runs
  const int weaken_now = weakening_any && weakening_live;
  if (weakening_any) {
    count = atom->ivector[count_index];
    fresh = atom->ivector[fresh_index];
  }

  // DAMP: 0 no dashpot, 1 one precomputed coefficient per type (equal
  // masses), 2 reduced mass per bond
  const int damp = damping_any ? (uniform_mass ? 1 : 2) : 0;
  if (evflag) dispatch<1>(damp, weaken_now);
  else dispatch<0>(damp, weaken_now);
  finish_breaks();
}

/* ---------------------------------------------------------------------- */

template <int EVFLAG> void BondHarmonicBreak::dispatch(int damp, int weaken_now)
{
  if (weaken_now) {
    if (damp == 1) eval<EVFLAG, 1, 1>();
    else if (damp == 2) eval<EVFLAG, 2, 1>();
    else eval<EVFLAG, 0, 1>();
  } else {
    if (damp == 1) eval<EVFLAG, 1, 0>();
    else if (damp == 2) eval<EVFLAG, 2, 0>();
    else eval<EVFLAG, 0, 0>();
  }
}

/* ----------------------------------------------------------------------
   the force loop. Per-type tables and LAMMPS's contiguous per-atom arrays
   are read through local restrict pointers: break_bond() is an opaque call,
   and without them the compiler reloads every member and row pointer per
   bond (measured: the dashpot cost 0.37 of the stock bond loop, now less).
------------------------------------------------------------------------- */

template <int EVFLAG, int DAMP, int WEAKEN> void BondHarmonicBreak::eval()
{
  const int nbondlist = neighbor->nbondlist;
  if (nbondlist == 0) return;    // also: a rank without atoms has no arrays
  const double *__restrict xf = atom->x[0];
  const double *__restrict vf = DAMP ? atom->v[0] : nullptr;
  double *__restrict ff = atom->f[0];
  const int *type = atom->type;
  const double *mass = atom->mass;
  const double *rmass = atom->rmass;
  const double *__restrict kk = k;
  const double *__restrict rr0 = r0;
  const double *__restrict rrb = rbreak;
  const double *__restrict dcoeff = damp_coeff;
  const double *__restrict drate = damp_rate;
  int **bondlist = neighbor->bondlist;
  const int nlocal = atom->nlocal;
  const int newton_bond = force->newton_bond;
  // breaks of this very step weaken from the next step on, also when the
  // step is evaluated again (setup after a restart)
  const int *fresh_now = (WEAKEN && update->ntimestep == fresh_step) ? fresh : nullptr;
  const int *cnt = WEAKEN ? count : nullptr;
  double ebond = 0.0;

  for (int n = 0; n < nbondlist; n++) {
    const int *bond = bondlist[n];
    const int btype = bond[2];
    if (btype <= 0) continue;    // broken earlier since the last neighbour build
    const int i1 = bond[0];
    const int i2 = bond[1];
    const double *x1 = xf + 3 * i1;
    const double *x2 = xf + 3 * i2;

    const double delx = x1[0] - x2[0];
    const double dely = x1[1] - x2[1];
    const double delz = x1[2] - x2[2];
    const double rsq = delx * delx + dely * dely + delz * delz;

    double rb = rrb[btype];
    if (WEAKEN) {
      int nweak = cnt[i1] + cnt[i2];
      if (fresh_now) nweak -= fresh_now[i1] + fresh_now[i2];
      rb *= breakup_length(btype, nweak);
    }
    if (rsq > rb * rb) {
      break_bond(n, i1, i2, sqrt(rsq));
      continue;
    }

    const double r = sqrt(rsq);
    const double rinv = (r > 0.0) ? 1.0 / r : 0.0;
    const double dr = r - rr0[btype];
    double fbond = -kk[btype] * dr * rinv;

    if (DAMP) {
      // dashpot 2 m_red / tau on the rate of change of the length
      double coeff = dcoeff[btype];
      if (DAMP == 2) {
        const double m1 = rmass ? rmass[i1] : mass[type[i1]];
        const double m2 = rmass ? rmass[i2] : mass[type[i2]];
        coeff = drate[btype] * (m1 * m2 / (m1 + m2));
      }
      const double *v1 = vf + 3 * i1;
      const double *v2 = vf + 3 * i2;
      const double vdotr =
          (v1[0] - v2[0]) * delx + (v1[1] - v2[1]) * dely + (v1[2] - v2[2]) * delz;
      fbond -= coeff * vdotr * (rinv * rinv);
    }

    if (EVFLAG) ebond = 0.5 * kk[btype] * dr * dr;

    if (newton_bond || i1 < nlocal) {
      double *f1 = ff + 3 * i1;
      f1[0] += delx * fbond;
      f1[1] += dely * fbond;
      f1[2] += delz * fbond;
    }
    if (newton_bond || i2 < nlocal) {
      double *f2 = ff + 3 * i2;
      f2[0] -= delx * fbond;
      f2[1] -= dely * fbond;
      f2[2] -= delz * fbond;
    }
    if (EVFLAG) ev_tally(i1, i2, nlocal, newton_bond, ebond, fbond, delx, dely, delz);
  }
}

/* ----------------------------------------------------------------------
   factor f^n on the breakup length after n breaks next to the bond
------------------------------------------------------------------------- */

double BondHarmonicBreak::breakup_length(int btype, int n) const
{
  if (n <= 0) return 1.0;
  if (n <= MAXPOWER) return weaken_power[btype][n];
  return pow(weaken[btype], n);
}

/* ----------------------------------------------------------------------
   break bond n of the bond list for good: drop it from the bond list and
   from the bond arrays of the local atoms that store it; the rank that
   records it (exactly one) also queues the weakening of its neighbours
------------------------------------------------------------------------- */

void BondHarmonicBreak::break_bond(int n, int i1, int i2, double r)
{
  const tagint *tag = atom->tag;
  const int nlocal = atom->nlocal;
  const int newton_bond = force->newton_bond;

  neighbor->bondlist[n][2] = 0;
  if (i1 < nlocal) remove_from_atom(i1, tag[i2]);
  if (!newton_bond && i2 < nlocal) remove_from_atom(i2, tag[i1]);

  // with newton_bond off a bond across ranks is seen by both ranks: the one
  // owning the atom with the smaller ID records it
  const bool records = newton_bond || i2 < nlocal || tag[i1] < tag[i2];
  if (!records) return;

  double **x = atom->x;
  const double time = simulation_time();
  breaks.push_back((double) update->ntimestep);
  breaks.push_back(time);
  breaks.push_back((double) std::min(tag[i1], tag[i2]));
  breaks.push_back((double) std::max(tag[i1], tag[i2]));
  for (int d = 0; d < 3; d++) breaks.push_back(0.5 * (x[i1][d] + x[i2][d]));
  breaks.push_back(r);
  break_atoms.push_back(i1);
  break_atoms.push_back(i2);
}

/* ----------------------------------------------------------------------
   simulated time of the current step for the break record: read_restart
   of the 29 Sep 2021 release restores the step but starts the time again
   at zero, so a run read from a restart counts on from the restart's time
------------------------------------------------------------------------- */

double BondHarmonicBreak::simulation_time() const
{
  if (restart_step >= 0 && update->atime == 0.0 && update->atimestep == restart_step)
    return restart_time + (update->ntimestep - restart_step) * update->dt;
  return update->atime + (update->ntimestep - update->atimestep) * update->dt;
}

/* ---------------------------------------------------------------------- */

void BondHarmonicBreak::remove_from_atom(int i, tagint partner)
{
  int *num_bond = atom->num_bond;
  tagint **bond_atom = atom->bond_atom;
  int **bond_type = atom->bond_type;
  const int last = num_bond[i] - 1;
  for (int m = 0; m <= last; m++) {
    if (bond_atom[i][m] == partner) {
      bond_atom[i][m] = bond_atom[i][last];
      bond_type[i][m] = bond_type[i][last];
      num_bond[i] = last;
      return;
    }
  }
}

/* ----------------------------------------------------------------------
   after the force loop: global count, record, weakening of neighbours.
   Weakening takes effect from the next step, so the result of a step does
   not depend on the order of the bond list (nor on the number of ranks).
------------------------------------------------------------------------- */

void BondHarmonicBreak::finish_breaks()
{
  int nlocal_breaks = breaks.size() / RECORD_SIZE;
  // every step: on one rank the reduction is skipped (for small systems
  // its latency is a few percent of the bond loop)
  int nall_breaks = nlocal_breaks;
  if (comm->nprocs > 1)
    MPI_Allreduce(&nlocal_breaks, &nall_breaks, 1, MPI_INT, MPI_SUM, world);
  if (nall_breaks == 0) return;

  nbroken_total += nall_breaks;
  atom->nbonds -= nall_breaks;
  fix_state->set_bonds_broken(nbroken_total);
  weakening_live = 1;

  // the fix gathers and writes the record at its own pace (thermo steps)
  if (fix_state->recording()) fix_state->add_breaks(breaks);

  if (weakening_any) {
    const int nall = atom->nlocal + atom->nghost;
    int *count_delta = fix_state->zeroed_counts(nall);
    for (std::size_t b = 0; b < break_atoms.size(); b++) count_delta[break_atoms[b]]++;
    fix_state->sum_onto_owners(count_delta);
    count = atom->ivector[count_index];
    fresh = atom->ivector[fresh_index];
    if (update->ntimestep != fresh_step) {
      std::fill(fresh, fresh + nall, 0);
      fresh_step = update->ntimestep;
    }
    for (int i = 0; i < atom->nlocal; i++) {
      count[i] += count_delta[i];
      fresh[i] += count_delta[i];
    }
    fix_state->copy_to_ghosts(count, fresh);
  }
}

/* ---------------------------------------------------------------------- */

void BondHarmonicBreak::allocate()
{
  allocated = 1;
  const int np1 = atom->nbondtypes + 1;
  memory->create(k, np1, "bond:k");
  memory->create(r0, np1, "bond:r0");
  memory->create(rbreak, np1, "bond:rbreak");
  memory->create(tau, np1, "bond:tau");
  memory->create(weaken, np1, "bond:weaken");
  memory->create(damp_rate, np1, "bond:damp_rate");
  memory->create(damp_coeff, np1, "bond:damp_coeff");
  memory->create(weaken_power, np1, MAXPOWER + 1, "bond:weaken_power");
  memory->create(setflag, np1, "bond:setflag");
  for (int i = 1; i < np1; i++) setflag[i] = 0;
}

/* ----------------------------------------------------------------------
   bond_style harmonic/break [file PATH] [append yes/no]
------------------------------------------------------------------------- */

void BondHarmonicBreak::settings(int narg, char **arg)
{
  check_not_hybrid();
  std::string path = record_path;
  bool append = false;
  int iarg = 0;
  while (iarg < narg) {
    if (strcmp(arg[iarg], "file") == 0) {
      if (iarg + 2 > narg) error->all(FLERR, std::string("bond_style harmonic/break: file needs a path"));
      path = arg[iarg + 1];
      iarg += 2;
    } else if (strcmp(arg[iarg], "append") == 0) {
      if (iarg + 2 > narg) error->all(FLERR, std::string("bond_style harmonic/break: append needs yes or no"));
      if (strcmp(arg[iarg + 1], "yes") == 0) append = true;
      else if (strcmp(arg[iarg + 1], "no") == 0) append = false;
      else error->all(FLERR, std::string("bond_style harmonic/break: append must be yes or no"));
      iarg += 2;
    } else {
      error->all(FLERR, std::string("bond_style harmonic/break: unknown keyword ") + arg[iarg] +
                     " (allowed: file, append)");
    }
  }
  if (append && path.empty())
    error->all(FLERR, std::string("bond_style harmonic/break: append needs a file"));

  // the fix opens the file (before a box exists there is no fix yet:
  // ensure_state_fix() hands the settings over once there is)
  record_path = path;
  record_append = append;
  record_pending = true;
  ensure_state_fix();
}

/* ----------------------------------------------------------------------
   bond_coeff N k l0 lbar tau f
------------------------------------------------------------------------- */

void BondHarmonicBreak::coeff(int narg, char **arg)
{
  if (narg != 6)
    error->all(FLERR, std::string("bond_coeff for harmonic/break needs 5 coefficients: k l0 lbar tau f"));
  if (!allocated) allocate();

  int ilo, ihi;
  utils::bounds(FLERR, arg[0], 1, atom->nbondtypes, ilo, ihi, error);

  // utils::numeric refuses "nan" and "inf" but reads 1e400 as inf
  const char *const names[5] = {"k", "l0", "lbar", "tau", "f"};
  double values[5];
  for (int m = 0; m < 5; m++) {
    values[m] = utils::numeric(FLERR, arg[m + 1], false, lmp);
    if (!std::isfinite(values[m]))
      error->all(FLERR, std::string("bond_coeff harmonic/break: ") + names[m] + " = " + arg[m + 1] +
                     " is not a finite number");
  }
  const double k_one = values[0];
  const double r0_one = values[1];
  const double rbreak_one = values[2];
  const double tau_one = values[3];
  const double weaken_one = values[4];

  if (!(k_one > 0.0))
    error->all(FLERR, "bond_coeff harmonic/break: k = " + num(k_one) + " must be > 0");
  if (!(r0_one > 0.0))
    error->all(FLERR, "bond_coeff harmonic/break: l0 = " + num(r0_one) + " must be > 0");
  if (!(rbreak_one > r0_one))
    error->all(FLERR,
               "bond_coeff harmonic/break: lbar = " + num(rbreak_one) + " must be > l0 = " +
                   num(r0_one));
  if (!(tau_one >= 0.0))
    error->all(FLERR,
               "bond_coeff harmonic/break: tau = " + num(tau_one) + " must be >= 0 (0: no damping)");
  if (!(weaken_one > 0.0 && weaken_one <= 1.0))
    error->all(FLERR,
               "bond_coeff harmonic/break: f = " + num(weaken_one) +
                   " must be in (0, 1] (1: no weakening)");

  int count_set = 0;
  for (int i = ilo; i <= ihi; i++) {
    k[i] = k_one;
    r0[i] = r0_one;
    rbreak[i] = rbreak_one;
    tau[i] = tau_one;
    weaken[i] = weaken_one;
    setflag[i] = 1;
    count_set++;
  }
  if (count_set == 0) error->all(FLERR, std::string("Incorrect args for bond coefficients"));
  ensure_state_fix();
}

/* ----------------------------------------------------------------------
   Bond::init() would only say "All bond coeffs are not set": name the
   types, and the usual cause
------------------------------------------------------------------------- */

void BondHarmonicBreak::init()
{
  const std::string missing = unset_types();
  if (!missing.empty())
    error->all(FLERR,
               "bond_style harmonic/break: no coefficients for bond type(s) " + missing + " of " +
                   std::to_string(atom->nbondtypes) +
                   ": give bond_coeff (or a Bond Coeffs section in the data file) after the last "
                   "bond_style command, which discards earlier coefficients");
  Bond::init();
}

/* ----------------------------------------------------------------------
   unset bond types as "2 3 ...", empty when all are set
------------------------------------------------------------------------- */

std::string BondHarmonicBreak::unset_types() const
{
  std::string list;
  int nunset = 0;
  for (int i = 1; i <= atom->nbondtypes; i++) {
    if (allocated && setflag[i]) continue;
    if (++nunset <= 10) list += (list.empty() ? "" : " ") + std::to_string(i);
    else if (nunset == 11) list += " ...";
  }
  return list;
}

/* ----------------------------------------------------------------------
   as a sub-style of bond_style hybrid, force->bond is the hybrid style:
   f_HARMONIC_BREAK, the ghost cut-off check and the restart data (hybrid
   keeps no coefficients, broken count or record path) would not reach
   this instance
------------------------------------------------------------------------- */

void BondHarmonicBreak::check_not_hybrid()
{
  if (force->bond != this)
    error->all(FLERR,
               std::string("bond_style harmonic/break cannot be a sub-style of bond_style hybrid "
                           "(its break count f_HARMONIC_BREAK, record and restart data need it to "
                           "be the only bond style): use it alone, for all bond types"));
}

/* ----------------------------------------------------------------------
   derived per-type values, the internal fixes, and checks of the set-up
------------------------------------------------------------------------- */

void BondHarmonicBreak::init_style()
{
  check_not_hybrid();    // also after read_restart, which skips settings()
  // breaks are bookkept once per call: rRESPA would call the style several
  // times per step, and weakening would lag the inner steps
  if (utils::strmatch(update->integrate_style, "^respa"))
    error->all(FLERR, std::string("bond_style harmonic/break does not support run_style respa"));

  damping_any = weakening_any = 0;
  for (int i = 1; i <= atom->nbondtypes; i++) {
    damp_rate[i] = tau[i] > 0.0 ? 2.0 / tau[i] : 0.0;
    if (tau[i] > 0.0) damping_any = 1;
    if (weaken[i] < 1.0) weakening_any = 1;
    weaken_power[i][0] = 1.0;
    for (int n = 1; n <= MAXPOWER; n++) weaken_power[i][n] = weaken_power[i][n - 1] * weaken[i];
  }

  if (damping_any && !comm->ghost_velocity)
    error->all(FLERR,
               std::string("bond_style harmonic/break with tau > 0 damps relative velocities and needs "
               "ghost velocities: add 'comm_modify vel yes'"));

  ensure_state_fix();

  // masses all equal (per type, no per-atom masses): m_red is a constant
  uniform_mass = !atom->rmass_flag && atom->mass;
  for (int i = 2; uniform_mass && i <= atom->ntypes; i++)
    if (atom->mass[i] != atom->mass[1]) uniform_mass = 0;
  for (int i = 1; i <= atom->nbondtypes; i++)
    damp_coeff[i] = uniform_mass ? damp_rate[i] * 0.5 * atom->mass[1] : damp_rate[i];

  if (weakening_any) {
    find_count_vectors();
    // counts may come from a data or restart file
    const int *n = atom->ivector[count_index];
    int any = 0;
    for (int i = 0; i < atom->nlocal && !any; i++) any = n[i] > 0;
    int any_all = 0;
    MPI_Allreduce(&any, &any_all, 1, MPI_INT, MPI_MAX, world);
    weakening_live = any_all || nbroken_total > 0;
  }
}

/* ----------------------------------------------------------------------
   per-atom counts of broken bonds, in a fix property/atom so that they
   migrate with their atoms and go into restart and data files; created
   here unless the input defined it (as it must to read them from a data
   file)
------------------------------------------------------------------------- */

void BondHarmonicBreak::find_count_vectors()
{
  const std::string definition = std::string(COUNT_FIX_ID) + " all property/atom i_" +
      COUNT_NAME + " i_" + FRESH_NAME + " ghost yes";
  int flag = -1, cols = -1, flag2 = -1, cols2 = -1;
  count_index = atom->find_custom(COUNT_NAME, flag, cols);
  fresh_index = atom->find_custom(FRESH_NAME, flag2, cols2);
  int ifix = modify->find_fix(COUNT_FIX_ID);
  if (count_index < 0 && fresh_index < 0) {
    // add_fix would replace a property/atom fix of this ID without a word,
    // and refuse one of another style with a message naming neither
    if (ifix >= 0)
      error->all(FLERR,
                 std::string("Fix ID ") + COUNT_FIX_ID +
                     " is reserved for the per-atom counts of bond_style harmonic/break ('fix " +
                     definition + "'); the fix of style " + modify->fix[ifix]->style +
                     " with this ID does not define them: give it another ID");
    modify->add_fix(definition);
    count_index = atom->find_custom(COUNT_NAME, flag, cols);
    fresh_index = atom->find_custom(FRESH_NAME, flag2, cols2);
    ifix = modify->find_fix(COUNT_FIX_ID);
  }
  if (count_index < 0 || fresh_index < 0 || flag != 0 || cols != 0 || flag2 != 0 || cols2 != 0)
    error->all(FLERR,
               "bond_style harmonic/break with f < 1 keeps per-atom counts in 'fix " + definition +
                   "'; an existing definition differs");
  // without ghost values the counts of new ghosts would be stale after a
  // neighbour list build
  if (ifix >= 0 && modify->fix[ifix]->comm_border == 0)
    error->all(FLERR, std::string("bond_style harmonic/break: fix ") + COUNT_FIX_ID +
                          " needs the keyword 'ghost yes': 'fix " + definition + "'");
}

/* ----------------------------------------------------------------------
   the internal fix exists as soon as there is a box, so that thermo_style
   and variables can refer to f_HARMONIC_BREAK right after bond_style
------------------------------------------------------------------------- */

void BondHarmonicBreak::ensure_state_fix()
{
  if (!domain->box_exist) return;
  int ifix = modify->find_fix(STATE_FIX_ID);
  if (ifix < 0) {
    modify->add_fix(std::string(STATE_FIX_ID) + " all HARMONIC/BREAK");
    ifix = modify->find_fix(STATE_FIX_ID);
  }
  fix_state = dynamic_cast<FixHarmonicBreak *>(modify->fix[ifix]);
  if (!fix_state)
    error->all(FLERR, std::string("Fix ID ") + STATE_FIX_ID +
                          " is reserved for the internal fix of bond_style harmonic/break; the "
                          "fix of style " + modify->fix[ifix]->style +
                          " with this ID needs another ID");
  fix_state->set_bond_state(nbroken_total, max_breakup_length());
  if (record_pending) {
    record_pending = false;
    fix_state->set_record(record_path, record_append);
  }
}

/* ----------------------------------------------------------------------
   the internal fix if it exists now (the input may have deleted it since
   ensure_state_fix())
------------------------------------------------------------------------- */

FixHarmonicBreak *BondHarmonicBreak::find_state_fix() const
{
  const int ifix = modify->find_fix(STATE_FIX_ID);
  return ifix < 0 ? nullptr : dynamic_cast<FixHarmonicBreak *>(modify->fix[ifix]);
}

/* ---------------------------------------------------------------------- */

double BondHarmonicBreak::max_breakup_length() const
{
  double longest = 0.0;
  for (int i = 1; i <= atom->nbondtypes; i++)
    if (allocated && setflag[i]) longest = std::max(longest, rbreak[i]);
  return longest;
}

/* ----------------------------------------------------------------------
   pair styles ask for it in their init_style(), which LAMMPS calls before
   Bond::init() checks the coefficients; init() stops the run then
------------------------------------------------------------------------- */

double BondHarmonicBreak::equilibrium_distance(int i)
{
  if (!allocated || !setflag[i]) return 0.0;
  return r0[i];
}

/* ----------------------------------------------------------------------
   write_data and write_restart with 'noinit' skip init(); they call this
   style on rank 0 only, hence error->one
------------------------------------------------------------------------- */

void BondHarmonicBreak::check_written_coeffs(const char *command)
{
  const std::string missing = unset_types();
  if (!missing.empty())
    error->one(FLERR, std::string("bond_style harmonic/break: ") + command +
                          " needs coefficients for every bond type; bond type(s) " + missing +
                          " have none");
}

/* ----------------------------------------------------------------------
   coefficients, broken count, step of the last breaks, simulated time and
   whether a break record is written. The record's location is not stored:
   after read_restart the input names it again (fix_modify HARMONIC_BREAK
   file PATH append yes), so a restart file holds no path and can be moved.
------------------------------------------------------------------------- */

void BondHarmonicBreak::write_restart(FILE *fp)
{
  check_written_coeffs("write_restart");
  const int n = atom->nbondtypes;
  fwrite(&k[1], sizeof(double), n, fp);
  fwrite(&r0[1], sizeof(double), n, fp);
  fwrite(&rbreak[1], sizeof(double), n, fp);
  fwrite(&tau[1], sizeof(double), n, fp);
  fwrite(&weaken[1], sizeof(double), n, fp);
  fwrite(&nbroken_total, sizeof(bigint), 1, fp);
  fwrite(&fresh_step, sizeof(bigint), 1, fp);
  const double now = simulation_time();
  fwrite(&now, sizeof(double), 1, fp);
  fwrite(&update->ntimestep, sizeof(bigint), 1, fp);
  // -1: a record was written, 0: none. Files of earlier versions have the
  // length of the record's path here, then the path
  const FixHarmonicBreak *fix = find_state_fix();
  const int record = (fix && fix->record_wanted()) ? -1 : 0;
  fwrite(&record, sizeof(int), 1, fp);
}

/* ---------------------------------------------------------------------- */

void BondHarmonicBreak::read_restart(FILE *fp)
{
  allocate();
  const int n = atom->nbondtypes;
  if (comm->me == 0) {
    utils::sfread(FLERR, &k[1], sizeof(double), n, fp, nullptr, error);
    utils::sfread(FLERR, &r0[1], sizeof(double), n, fp, nullptr, error);
    utils::sfread(FLERR, &rbreak[1], sizeof(double), n, fp, nullptr, error);
    utils::sfread(FLERR, &tau[1], sizeof(double), n, fp, nullptr, error);
    utils::sfread(FLERR, &weaken[1], sizeof(double), n, fp, nullptr, error);
    utils::sfread(FLERR, &nbroken_total, sizeof(bigint), 1, fp, nullptr, error);
    utils::sfread(FLERR, &fresh_step, sizeof(bigint), 1, fp, nullptr, error);
    utils::sfread(FLERR, &restart_time, sizeof(double), 1, fp, nullptr, error);
    utils::sfread(FLERR, &restart_step, sizeof(bigint), 1, fp, nullptr, error);
  }
  MPI_Bcast(&fresh_step, 1, MPI_LMP_BIGINT, 0, world);
  MPI_Bcast(&restart_time, 1, MPI_DOUBLE, 0, world);
  MPI_Bcast(&restart_step, 1, MPI_LMP_BIGINT, 0, world);
  int record = 0;
  if (comm->me == 0) {
    utils::sfread(FLERR, &record, sizeof(int), 1, fp, nullptr, error);
    // an earlier version's path: skipped, the input names the file again
    if (record > 0) {
      std::vector<char> skipped(record);
      utils::sfread(FLERR, skipped.data(), sizeof(char), record, fp, nullptr, error);
    }
  }
  MPI_Bcast(&record, 1, MPI_INT, 0, world);
  MPI_Bcast(&k[1], n, MPI_DOUBLE, 0, world);
  MPI_Bcast(&r0[1], n, MPI_DOUBLE, 0, world);
  MPI_Bcast(&rbreak[1], n, MPI_DOUBLE, 0, world);
  MPI_Bcast(&tau[1], n, MPI_DOUBLE, 0, world);
  MPI_Bcast(&weaken[1], n, MPI_DOUBLE, 0, world);
  MPI_Bcast(&nbroken_total, 1, MPI_LMP_BIGINT, 0, world);
  for (int i = 1; i <= n; i++) setflag[i] = 1;
  ensure_state_fix();
  // until fix_modify HARMONIC_BREAK file ... names the record's file, a run
  // stops with a message saying so
  if (fix_state) fix_state->expect_record(record != 0);
}

/* ---------------------------------------------------------------------- */

void BondHarmonicBreak::write_data(FILE *fp)
{
  check_written_coeffs("write_data");
  for (int i = 1; i <= atom->nbondtypes; i++)
    fprintf(fp, "%d %.15g %.15g %.15g %.15g %.15g\n", i, k[i], r0[i], rbreak[i], tau[i],
            weaken[i]);
}

/* ----------------------------------------------------------------------
   energy and force of one bond, the formula of compute(); a bond that
   would break has neither
------------------------------------------------------------------------- */

double BondHarmonicBreak::single(int btype, double rsq, int i, int j, double &fforce)
{
  fforce = 0.0;
  double rb = rbreak[btype];
  int flag, cols;
  const int index = atom->find_custom(COUNT_NAME, flag, cols);
  const int index_fresh = atom->find_custom(FRESH_NAME, flag, cols);
  if (weaken[btype] < 1.0 && index >= 0 && index_fresh >= 0) {
    const int *n = atom->ivector[index];
    const int *nf = atom->ivector[index_fresh];
    int nweak = n[i] + n[j];
    if (update->ntimestep == fresh_step) nweak -= nf[i] + nf[j];
    rb *= breakup_length(btype, nweak);
  }
  if (rsq > rb * rb) return 0.0;

  const double r = sqrt(rsq);
  const double dr = r - r0[btype];
  if (r > 0.0) fforce = -k[btype] * dr / r;
  if (tau[btype] > 0.0 && rsq > 0.0) {
    double **x = atom->x;
    double **v = atom->v;
    const double m1 = atom->rmass ? atom->rmass[i] : atom->mass[atom->type[i]];
    const double m2 = atom->rmass ? atom->rmass[j] : atom->mass[atom->type[j]];
    double vdotr = 0.0;
    for (int d = 0; d < 3; d++) vdotr += (v[i][d] - v[j][d]) * (x[i][d] - x[j][d]);
    fforce -= (2.0 / tau[btype]) * (m1 * m2 / (m1 + m2)) * vdotr / rsq;
  }
  return 0.5 * k[btype] * dr * dr;
}

/* ---------------------------------------------------------------------- */

void *BondHarmonicBreak::extract(const char *str, int &dim)
{
  dim = 1;
  if (strcmp(str, "k") == 0) return (void *) k;
  if (strcmp(str, "r0") == 0) return (void *) r0;
  if (strcmp(str, "lbar") == 0) return (void *) rbreak;
  if (strcmp(str, "tau") == 0) return (void *) tau;
  if (strcmp(str, "f") == 0) return (void *) weaken;
  return nullptr;
}

/* ---------------------------------------------------------------------- */

double BondHarmonicBreak::memory_usage()
{
  double bytes = Bond::memory_usage();
  bytes += (double) breaks.capacity() * sizeof(double);
  bytes += (double) break_atoms.capacity() * sizeof(int);
  return bytes;
}
