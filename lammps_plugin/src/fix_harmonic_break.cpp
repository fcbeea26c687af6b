/* ----------------------------------------------------------------------
   Fragmentation styles for LAMMPS: internal fix HARMONIC/BREAK.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#include "fix_harmonic_break.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "lammps_compat.h"
#include "memory.h"
#include "neighbor.h"
#include "output.h"
#include "update.h"
#include "utils.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <string>

using namespace LAMMPS_NS;
using namespace FixConst;

namespace {
// pending holds the call number before the RECORD_SIZE values of a break
constexpr int STRIDE = FixHarmonicBreak::RECORD_SIZE + 1;

// The record's line is "%.0f %.12g %.0f %.0f %.12g %.12g %.12g %.12g\n".
// printf takes 0.3 us per number, most of the cost of the record;
// std::to_chars, specified to give printf's text (checked on 1.5e7 values,
// all exponents, NaN, inf, rounding ties), takes 0.1 us, and integers far
// less.

// v as %.0f prints it
char *put_integral(char *p, char *end, double v)
{
  if (v == std::floor(v) && std::fabs(v) < 9.0e15 && !(v == 0.0 && std::signbit(v)))
    return std::to_chars(p, end, static_cast<long long>(v)).ptr;
  const int n = snprintf(p, end - p, "%.0f", v);    // never for steps and IDs
  return p + std::max(0, std::min(n, static_cast<int>(end - p) - 1));
}

// v as %.12g prints it
char *put_general(char *p, char *end, double v)
{
  return std::to_chars(p, end, v, std::chars_format::general, 12).ptr;
}
}    // namespace

/* ---------------------------------------------------------------------- */

FixHarmonicBreak::FixHarmonicBreak(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), forward_first(nullptr), forward_second(nullptr), reverse_values(nullptr),
    counts(nullptr), nmax_counts(0), broken_total(0), longest_breakup(0.0), record_fp(nullptr), record_expected(false), flush_every(0), ncalls(0.0)
{
  if (narg != 3) error->all(FLERR, std::string("Illegal fix HARMONIC/BREAK command: takes no arguments"));
  vector_flag = 1;
  size_vector = 2;
  global_freq = 1;
  extvector = 0;
  comm_forward = 2;
  comm_reverse = 1;
  // end_of_step() is called every step and decides whether to flush: the
  // steps of thermo output and restart files need not be multiples of
  // anything
  nevery = 1;
  // write_restart_file() is called at the end of every restart write
  restart_file = 1;
}

/* ----------------------------------------------------------------------
   the breaks not yet written go to the file: all ranks destroy their
   instance together (unfix, clear, end of LAMMPS). Comm may be gone
   already, hence no use of it in flush()
------------------------------------------------------------------------- */

FixHarmonicBreak::~FixHarmonicBreak()
{
  flush();
  close_record();
  memory->destroy(counts);
}

/* ----------------------------------------------------------------------
   the bond style this fix serves is the one in use (by name: the fix knows
   the bond style only through what it is told)
------------------------------------------------------------------------- */

bool FixHarmonicBreak::bond_style_active() const
{
  return force->bond && force->bond_style && strcmp(force->bond_style, "harmonic/break") == 0;
}

/* ---------------------------------------------------------------------- */

void FixHarmonicBreak::set_bond_state(bigint broken, double longest)
{
  broken_total = broken;
  longest_breakup = longest;
}

/* ---------------------------------------------------------------------- */

int *FixHarmonicBreak::zeroed_counts(int nall)
{
  if (nall > nmax_counts) {
    nmax_counts = atom->nmax > nall ? atom->nmax : nall;
    memory->destroy(counts);
    memory->create(counts, nmax_counts, "harmonic/break:counts");
  }
  std::fill(counts, counts + nall, 0);
  return counts;
}

/* ---------------------------------------------------------------------- */

void FixHarmonicBreak::sum_onto_owners(int *per_atom)
{
  reverse_values = per_atom;
  fragment::reverse_comm(comm, this, 1);
  reverse_values = nullptr;
}

/* ---------------------------------------------------------------------- */

void FixHarmonicBreak::copy_to_ghosts(int *first, int *second)
{
  forward_first = first;
  forward_second = second;
  fragment::forward_comm(comm, this, 2);
  forward_first = forward_second = nullptr;
}

/* ---------------------------------------------------------------------- */

int FixHarmonicBreak::setmask()
{
  return END_OF_STEP;
}

/* ----------------------------------------------------------------------
   a restart file that had a record names no file: the input must give it
   again before a run (write_data, write_restart and -restart2data need
   none)
------------------------------------------------------------------------- */

void FixHarmonicBreak::init()
{
  if (record_expected && update->whichflag != 0)
    error->all(FLERR,
               std::string("bond_style harmonic/break: the restart file read was written with a "
                           "break record, and restart files do not keep its location: after "
                           "read_restart, add 'fix_modify ") + id +
                   " file PATH append yes' to continue it in PATH (or 'fix_modify " + id +
                   " file none' for no record)");
}

/* ----------------------------------------------------------------------
   both elements of a bond up to its breakup length must be known to the
   rank that computes it: the ghost cut-off must reach that far. Breaks of
   the set-up's force computation are written before its thermo output.
------------------------------------------------------------------------- */

void FixHarmonicBreak::setup(int /*vflag*/)
{
  if (bond_style_active()) {
    const bool ghosts = comm->nprocs > 1 || domain->xperiodic || domain->yperiodic ||
        domain->zperiodic;
    const double cutghost = neighbor->cutneighmax > comm->cutghostuser ? neighbor->cutneighmax
                                                                        : comm->cutghostuser;
    // a bond is tested for breaking one step after its partner was last
    // placed in the ghost shell: allow a skin's travel beyond lbar
    const double need = longest_breakup + neighbor->skin;
    if (ghosts && cutghost < need) {
      char buf[256];
      snprintf(buf, sizeof(buf),
               "bond_style harmonic/break: the ghost cut-off %g is shorter than the longest "
               "breakup length plus the neighbour skin, %g; use 'comm_modify cutoff %g' or more",
               cutghost, need, need);
      error->all(FLERR, std::string(buf));
    }
  }
  flush();
}

/* ---------------------------------------------------------------------- */

void FixHarmonicBreak::min_setup(int /*vflag*/)
{
  flush();
}

/* ----------------------------------------------------------------------
   flush on every step with thermo output (LAMMPS's next_thermo: thermo N,
   thermo v_name and the last step of a run alike), every flush_every steps
   instead if set, and before a restart file of the restart command. With
   'thermo 0' (output at the first and last step only) every
   FLUSH_EVERY_NO_THERMO steps too. Output::write() comes after
   end_of_step(), so the thermo line of a step never precedes its breaks.
------------------------------------------------------------------------- */

void FixHarmonicBreak::end_of_step()
{
  if (!recording()) return;
  const bigint step = update->ntimestep;
  bool due;
  if (flush_every > 0) {
    due = step % flush_every == 0;
  } else {
    due = step == output->next_thermo;
    if (output->thermo_every == 0 && !output->var_thermo)
      due = due || step % FLUSH_EVERY_NO_THERMO == 0;
  }
  if (output->restart_flag && step == output->next_restart) due = true;
  if (due) flush();
}

/* ---------------------------------------------------------------------- */

void FixHarmonicBreak::post_run()
{
  flush();
}

/* ----------------------------------------------------------------------
   called on all ranks at the end of every restart write (write_restart,
   the restart command, during a run or a minimization): the record then
   holds every break up to the restart's step
------------------------------------------------------------------------- */

void FixHarmonicBreak::write_restart_file(const char * /*file*/)
{
  flush();
}

/* ----------------------------------------------------------------------
   fix_modify HARMONIC_BREAK file PATH|none [append yes|no]
   fix_modify HARMONIC_BREAK flush N
------------------------------------------------------------------------- */

int FixHarmonicBreak::modify_param(int narg, char **arg)
{
  const std::string me = std::string("fix_modify ") + id + ": ";
  if (strcmp(arg[0], "file") == 0) {
    if (narg < 2) error->all(FLERR, me + "file needs a path (or none)");
    int used = 2;
    bool append = false;
    if (narg >= 3 && strcmp(arg[2], "append") == 0) {
      if (narg < 4) error->all(FLERR, me + "append needs yes or no");
      if (strcmp(arg[3], "yes") == 0) append = true;
      else if (strcmp(arg[3], "no") != 0) error->all(FLERR, me + "append must be yes or no");
      used = 4;
    }
    std::string path = arg[1];
    if (path == "none") {
      if (append) error->all(FLERR, me + "append needs a file, not none");
      path.clear();
    }
    set_record(path, append);
    return used;
  }
  if (strcmp(arg[0], "append") == 0)
    error->all(FLERR, me + "append belongs after file PATH: 'fix_modify " + id +
                          " file PATH append yes'");
  if (strcmp(arg[0], "flush") == 0) {
    if (narg < 2) error->all(FLERR, me + "flush needs a number of steps (0: at thermo output)");
    const int n = utils::inumeric(FLERR, arg[1], false, lmp);
    if (n < 0) error->all(FLERR, me + "flush " + arg[1] + " must be >= 0 (0: at thermo output)");
    flush_every = n;
    return 2;
  }
  return 0;
}

/* ----------------------------------------------------------------------
   start a record in path ("": none) after writing what the previous one
   still holds
------------------------------------------------------------------------- */

void FixHarmonicBreak::set_record(const std::string &path, bool append)
{
  flush();
  close_record();
  record_path = path;
  record_expected = false;
  open_record(append);
}

/* ---------------------------------------------------------------------- */

void FixHarmonicBreak::open_record(bool append)
{
  if (record_path.empty()) return;
  int ok = 1;
  if (comm->me == 0) {
    record_fp = fopen(record_path.c_str(), append ? "a" : "w");
    if (!record_fp) {
      ok = 0;
    } else if (ftell(record_fp) == 0) {
      fprintf(record_fp, "# harmonic/break bond breaks (units of the run, time from atime)\n");
      fprintf(record_fp, "# step time id1 id2 x y z length\n");
      fflush(record_fp);
    }
  }
  MPI_Bcast(&ok, 1, MPI_INT, 0, world);
  if (!ok) {
    const std::string path = record_path;
    record_path.clear();
    error->all(FLERR, "bond_style harmonic/break: cannot open break record file " + path);
  }
}

/* ---------------------------------------------------------------------- */

void FixHarmonicBreak::close_record()
{
  if (record_fp) fclose(record_fp);
  record_fp = nullptr;
}

/* ----------------------------------------------------------------------
   called by the bond style on all ranks after a force computation with
   breaks (on any rank), while a record is written
------------------------------------------------------------------------- */

void FixHarmonicBreak::add_breaks(const std::vector<double> &breaks)
{
  ncalls += 1.0;
  const std::size_t n = breaks.size() / RECORD_SIZE;
  for (std::size_t b = 0; b < n; b++) {
    pending.push_back(ncalls);
    pending.insert(pending.end(), breaks.begin() + b * RECORD_SIZE,
                   breaks.begin() + (b + 1) * RECORD_SIZE);
  }
}

/* ----------------------------------------------------------------------
   gather the pending breaks of all ranks on rank 0 and append them to the
   record (collective)
------------------------------------------------------------------------- */

void FixHarmonicBreak::flush()
{
  if (!recording()) {
    pending.clear();
    return;
  }
  int me = 0, nprocs = 1;
  MPI_Comm_rank(world, &me);
  MPI_Comm_size(world, &nprocs);
  if (nprocs == 1) {
    if (!pending.empty()) write_record(pending);
    pending.clear();
    return;
  }
  int nsend = pending.size();
  std::vector<int> counts(me == 0 ? nprocs : 0), displs(me == 0 ? nprocs : 0);
  MPI_Gather(&nsend, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, world);
  std::vector<double> all;
  int total = 0;
  if (me == 0) {
    for (int p = 0; p < nprocs; p++) {
      displs[p] = total;
      total += counts[p];
    }
    all.resize(total);
  }
  MPI_Gatherv(pending.data(), nsend, MPI_DOUBLE, all.data(), counts.data(), displs.data(),
              MPI_DOUBLE, 0, world);
  if (me == 0 && total > 0) write_record(all);
  pending.clear();
}

/* ----------------------------------------------------------------------
   rank 0: append the gathered breaks in the order of the calls of the bond
   style that found them, sorted by atom IDs within a call, so that the
   record does not depend on the number of ranks nor on how often it is
   flushed
------------------------------------------------------------------------- */

void FixHarmonicBreak::write_record(std::vector<double> &all)
{
  if (!record_fp) return;
  const std::size_t nrecords = all.size() / STRIDE;
  std::vector<std::size_t> order(nrecords);
  for (std::size_t b = 0; b < nrecords; b++) order[b] = b;
  std::stable_sort(order.begin(), order.end(), [&all](std::size_t a, std::size_t b) {
    const double *ra = &all[a * STRIDE], *rb = &all[b * STRIDE];
    if (ra[0] != rb[0]) return ra[0] < rb[0];
    return (ra[3] < rb[3]) || (ra[3] == rb[3] && ra[4] < rb[4]);
  });
  // %.0f has at most 309 digits, %.12g 18 characters
  constexpr std::size_t LINE = 2048, CHUNK = 1 << 20;
  std::string text;
  text.reserve(CHUNK + LINE);
  char line[LINE];
  char *const end = line + LINE;
  for (std::size_t b : order) {
    const double *rec = &all[b * STRIDE + 1];
    char *p = put_integral(line, end, rec[0]);
    *p++ = ' ';
    p = put_general(p, end, rec[1]);
    *p++ = ' ';
    p = put_integral(p, end, rec[2]);
    *p++ = ' ';
    p = put_integral(p, end, rec[3]);
    for (int k = 4; k < RECORD_SIZE; k++) {
      *p++ = ' ';
      p = put_general(p, end, rec[k]);
    }
    *p++ = '\n';
    text.append(line, p - line);
    if (text.size() >= CHUNK) {
      fwrite(text.data(), 1, text.size(), record_fp);
      text.clear();
    }
  }
  fwrite(text.data(), 1, text.size(), record_fp);
  fflush(record_fp);
}

/* ----------------------------------------------------------------------
   [0] bonds broken so far, [1] surviving bonds
------------------------------------------------------------------------- */

double FixHarmonicBreak::compute_vector(int n)
{
  if (!bond_style_active())
    error->all(FLERR, std::string("Fix HARMONIC/BREAK needs bond_style harmonic/break"));
  if (n == 0) return (double) broken_total;
  return (double) atom->nbonds;
}

/* ---------------------------------------------------------------------- */

double FixHarmonicBreak::memory_usage()
{
  return (double) pending.capacity() * sizeof(double) + (double) nmax_counts * sizeof(int);
}

/* ---------------------------------------------------------------------- */

int FixHarmonicBreak::pack_forward_comm(int n, int *list, double *buf, int /*pbc_flag*/,
                                        int * /*pbc*/)
{
  int m = 0;
  for (int i = 0; i < n; i++) {
    buf[m++] = forward_first[list[i]];
    buf[m++] = forward_second[list[i]];
  }
  return m;
}

/* ---------------------------------------------------------------------- */

void FixHarmonicBreak::unpack_forward_comm(int n, int first, double *buf)
{
  int m = 0;
  for (int i = first; i < first + n; i++) {
    forward_first[i] = static_cast<int>(buf[m++]);
    forward_second[i] = static_cast<int>(buf[m++]);
  }
}

/* ---------------------------------------------------------------------- */

int FixHarmonicBreak::pack_reverse_comm(int n, int first, double *buf)
{
  for (int i = 0; i < n; i++) buf[i] = reverse_values[first + i];
  return n;
}

/* ---------------------------------------------------------------------- */

void FixHarmonicBreak::unpack_reverse_comm(int n, int *list, double *buf)
{
  for (int i = 0; i < n; i++) reverse_values[list[i]] += static_cast<int>(buf[i]);
}
