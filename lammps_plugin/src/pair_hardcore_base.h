/* -*- c++ -*- ----------------------------------------------------------
   Fragmentation styles for LAMMPS: what pair_style hardcore/inelastic and
   hardcore/impulse share. Both hold a contact distance d and a restitution
   eta per type pair, read them from pair_coeff and data files in the same
   form, write them to restart and data files alike, and report the same
   diagnostics; they differ in how a contact is resolved.
   SPDX-License-Identifier: GPL-2.0-or-later
------------------------------------------------------------------------- */

#ifndef FRAGMENT_PAIR_HARDCORE_BASE_H
#define FRAGMENT_PAIR_HARDCORE_BASE_H

#include "pair.h"

#include <string>

namespace LAMMPS_NS {

class PairHardcoreBase : public Pair {
 public:
  // ``style``: the style's name, in every message
  PairHardcoreBase(class LAMMPS *, const char *style);
  ~PairHardcoreBase() override;
  void coeff(int, char **) override;
  void write_restart(FILE *) override;
  void read_restart(FILE *) override;
  void write_data(FILE *) override;
  void write_data_all(FILE *) override;
  void *extract(const char *, int &) override;

 protected:
  const std::string style;     // "hardcore/inelastic", "hardcore/impulse"
  double **d, **eta;           // contact distance and restitution per type pair
  double maxoverlap;           // overlap that stops the run, fraction of d
  double contact_skin_user;    // keyword value; < 0: automatic
  double contact_skin;         // in use (set by init_style)

  // entries of pvector (compute pair STYLE), on energy steps
  enum { APPROACHING = 0, APPROACH_ENERGY = 1, IN_CONTACT = 2, MAX_PAIR_ENERGY = 3, NEXTRA = 4 };

  // setflag, cutsq, d and eta; a style allocates its own arrays after these
  virtual void allocate();
  // called once pair_coeff has set its pairs
  virtual void coeffs_set() {}
  // the set-up both need: cores between bonded elements, ghost velocities
  void check_setup(const char *why_velocities);
  bool bond_rest_lengths_known() const;
  void check_written_coeffs();
};

}    // namespace LAMMPS_NS

#endif
