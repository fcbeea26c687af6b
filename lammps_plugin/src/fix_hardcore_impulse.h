/* -*- c++ -*- ----------------------------------------------------------
   Fragmentation styles for LAMMPS: internal fix HARDCORE/IMPULSE, created
   by pair_style hardcore/impulse. After the positions of a step have been
   updated (pre_force: after LAMMPS has communicated them and rebuilt its
   lists, before the forces), it finds the pairs whose hard cores met
   during the step's free flight and resolves each as the exact inelastic
   two-body collision at the moment of contact: the normal relative
   velocity reversed and multiplied by eta, the tangential one kept, the
   positions moved to where the collision would have put them. Several
   collisions of one element within a step are resolved in the order of
   their contact times, in rounds ("sweeps") that are the same on any
   number of MPI ranks.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#ifndef FRAGMENT_FIX_HARDCORE_IMPULSE_H
#define FRAGMENT_FIX_HARDCORE_IMPULSE_H

#include "fix.h"
#include "sparse_pairs.h"

#include <cstdint>
#include <utility>
#include <vector>

namespace LAMMPS_NS {

class PairHardcoreImpulse;

class FixHardcoreImpulse : public Fix {
 public:
  FixHardcoreImpulse(class LAMMPS *, int, char **);
  ~FixHardcoreImpulse() override;
  int setmask() override;
  void init() override;
  void setup(int) override;
  void setup_pre_force(int) override;
  void pre_force(int) override;
  double compute_vector(int) override;
  double memory_usage() override;

  int pack_forward_comm(int, int *, double *, int, int *) override;
  void unpack_forward_comm(int, int, double *) override;

  // this rank's share of the collisions of the last step and the largest
  // approach energy of one of them (read by the pair style's diagnostics)
  double step_collisions() const { return step_count; }
  double step_max_energy() const { return step_max; }
  // candidate pairs: every pair of a local atom closer than d + skin when
  // LAMMPS last built its lists (i local), if current
  bool candidates_current() const;
  const std::vector<int> &candidate_i() const { return cand_i; }
  const std::vector<int> &candidate_j() const { return cand_j; }

  enum { NVECTOR = 9 };

 private:
  PairHardcoreImpulse *pair;

  // contact list: pairs of the pair style's neighbour list whose closest
  // approach was below d + contact_skin when last looked at (build and
  // rescans in the .cpp)
  struct Contact {
    int i, j;
  };
  std::vector<Contact> contacts;
  std::vector<double> event_time;        // per contact, this sweep; < 0: none
  std::vector<bigint> contact_stamp;     // per contact: in the active set
  // candidate pairs (a local atom first) and each atom's candidates (CSR)
  std::vector<int> cand_i, cand_j, cand_first, cand_rows;
  std::vector<int> member;               // per candidate: contact index + 1, 0: none
  std::vector<int> fill;
  // the sparse cell list of build_candidates()
  fragment::SparsePairs sparse;
  // reference line of each atom: position at the build's time, velocity
  enum { REF_SIZE = 6, HORIZON_MIN = 8, HORIZON_MAX = 128 };
  std::vector<double> ref;
  bigint built_ncalls;
  int built_nall;
  bigint build_step;    // times are counted from the end of this step
  double horizon;       // the list is built anew after this time
  double built_dt;
  // contacts to look at in this sweep, those with a collision, atoms
  // changed, contacts added within the step
  std::vector<int> active, candidates, changed_atoms, added;

  // per-atom values of the current step, valid where their stamp is the
  // current one (so that nothing needs resetting between steps)
  int nmax;
  double *tau;            // start of the atom's current straight path within the step
  double *minkey;         // 3 per atom: (time, tag, tag) of its earliest collision
  bigint *tau_stamp, *key_stamp, *changed_stamp;
  bigint step_id;                 // stamp of tau: this step
  bigint stamp_counter;           // source of the two stamps below
  bigint key_id, change_id;       // stamps of this sweep's keys and changes

  // what the next forward / reverse communication transfers
  enum { COMM_KEYS, COMM_STATE } comm_mode;

  // statistics: this rank's share; last_* and the capped count are global
  double step_count, step_max, total_count, total_dissipated;
  int last_sweeps;
  bigint capped_steps;
  bigint vector_step;
  bigint nbuilds;         // of the contact list (same on all ranks)
  bigint total_sweeps;    // over all steps (same on all ranks)
  bigint nrescans;        // atoms rescanned for the contact list (this rank)
  bigint ncandidate_builds;
  double vector_values[3];

  void grow(int n);
  void build_candidates();
  void build_contact_list(double dt);
  int horizon_steps(double dt) const;
  void rescan_strays(double dt, double now);
  void update_contact_list(double dt);
  bool consider(int id, int i, int j, double dt);
  void rescan(int a, double dt, std::vector<int> *added);
  bool left_reference(int a, double back, double now) const;
  void set_reference(int a, double now);
  void add_contacts_of(int a, bigint mark);
  void push_active(int m, bigint mark);
  double collision_time(int i, int j, double dt) const;
  void collide(int i, int j, double t, double dt);
  bool key_is(int i, double t, double ta, double tb) const;
  void merge_key(int i, double t, double ta, double tb);
  double atom_tau(int i) const { return tau_stamp[i] == step_id ? tau[i] : 0.0; }
  void mark_changed(int i)
  {
    if (changed_stamp[i] == change_id) return;
    changed_stamp[i] = change_id;
    changed_atoms.push_back(i);
  }
  bool changed(int i) const { return changed_stamp[i] == change_id; }
  void check_start_overlap(int i, int j, double dt);
};

}    // namespace LAMMPS_NS

#endif
