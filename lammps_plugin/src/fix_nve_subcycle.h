/* -*- c++ -*- ----------------------------------------------------------
   Fragmentation styles for LAMMPS: fix nve/subcycle. Velocity Verlet whose
   step is the bonds' and whose contacts (pair_style hardcore/inelastic)
   are integrated in N substeps, only on the elements that touch within
   the step; every other element drifts in one piece.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#ifndef FRAGMENT_FIX_NVE_SUBCYCLE_H
#define FRAGMENT_FIX_NVE_SUBCYCLE_H

#include "fix.h"
#include "sparse_pairs.h"

#include <vector>

namespace LAMMPS_NS {

class PairHardcoreInelastic;

class FixNVESubcycle : public Fix {
 public:
  FixNVESubcycle(class LAMMPS *, int, char **);
  ~FixNVESubcycle() override;
  int setmask() override;
  void init() override;
  void setup(int) override;
  void initial_integrate(int) override;
  void final_integrate() override;
  void reset_dt() override;
  double compute_vector(int) override;
  void *extract(const char *, int &) override;
  double memory_usage() override;
  void grow_arrays(int) override;
  void copy_arrays(int, int, int) override;
  void set_arrays(int) override;
  int pack_exchange(int, double *) override;
  int unpack_exchange(int, double *) override;
  int pack_forward_comm(int, int *, double *, int, int *) override;
  void unpack_forward_comm(int, int, double *) override;

  int substeps() const { return nsub; }
  // every pair closer than the longest d + the neighbour skin when LAMMPS
  // last rebuilt its lists (rebuilt here if it has since): the pair
  // style's energies and diagnostics
  void candidate_pairs(const std::vector<int> *&pi, const std::vector<int> *&pj);

  enum { NVECTOR = 5, HORIZON = 32, COMM_SIZE = 7 };
  static constexpr double START_MARGIN = 1.0e-10;

 private:
  int nsub;                       // substeps per step
  double dtv, dtf;
  double last_hf;    // h/2 of this step's substeps (0: none), for the last kick
  PairHardcoreInelastic *pair;

  // the candidate pairs (every pair closer than the longest d + the
  // neighbour skin, from a sparse cell list) and each atom's (CSR, both
  // ways), rebuilt when LAMMPS rebuilds its lists
  fragment::SparsePairs sparse;
  std::vector<int> adj_first, adj_other, pair_i, pair_j;
  bigint adj_ncalls;
  int adj_nall;
  // the near pairs: those whose reference lines (each atom's position and
  // velocity at the build, extrapolated) come within d + near_skin before
  // the horizon; each atom's near pairs (CSR, indices into pair_i/pair_j)
  std::vector<int> near_pairs, near_first, near_other;
  std::vector<int> fill;      // scratch of the per-atom lists
  std::vector<double> ref;    // 6 per atom: x and v at the build
  double near_skin;           // 0: every pair of the list is near
  bigint near_step;           // the build's step
  int near_horizon;           // steps
  double near_dt;             // the step the lines were built for

  // per atom: the contact force at the last substep (kept from step to
  // step, moves with its atom: LAMMPS's f holds the bond forces only);
  // this step's start of the drift and the stamp of the step the atom
  // was made active in
  double **f_contact;
  int fc_nmax;
  int nmax;
  double **x_start;
  bigint *active_stamp, *expanded_stamp;
  std::vector<bigint> pair_stamp;    // per pair: listed in `touching` this step
  bigint stamp;

  std::vector<int> active;       // atoms integrated in substeps this step
  std::vector<int> touching;     // pairs with an active atom

  // statistics: last step's active atoms and pairs; substep work so far;
  // builds of the near list
  double last_active, last_pairs, total_atom_substeps, total_steps, near_builds;

  void grow(int n);
  void build_adjacency();
  void build_near(double now);
  bool near_current(double now) const;
  double deviation_sq(int a, double t, double now) const;
  void expand(int a);
  void activate(int a, double t, bool zero_force);
  void mark_active(int a);
  void exchange_ghosts();
  void contact_forces(double t);
};

}    // namespace LAMMPS_NS

#endif
