"""The contact method, one object per value of ``[numerics] contact_method``.

Each carries what the method changes: its LAMMPS pair style, its limit on
the time step with the derivation line that states it, the check of a
user's time step, and the length a stable step may move an element. The
numerics (:mod:`workflow.numerics`) and the data file ask it; nothing else
spells the two methods.
"""
from dataclasses import dataclass
import math

from rundir.styles import W0_DT_MAX

from .errors import bad

__all__ = ["ContactMethod", "CONTACT_METHODS", "contact_method"]


@dataclass(frozen=True)
class ContactMethod:
    """``spring`` (default): stiff spring-dashpot cores, ``pair_style
    hardcore/inelastic``, resolved by the time step; ``impulse``: perfectly
    hard cores whose collisions ``pair_style hardcore/impulse`` resolves
    within each step (docs/decisions.md 5.2.34); ``subcycle``: the springs'
    cores integrated by ``fix nve/subcycle`` in substeps of the contacts'
    step, only by the elements that touch, within a step limited by the
    bonds and by how far a pair closes (docs/decisions.md 5.2.58)."""
    name: str
    pair_style: str

    @property
    def hard(self):
        return self.name == "impulse"

    @property
    def subcycled(self):
        return self.name == "subcycle"

    def move_fraction(self, nm):
        """The fraction of d a pair approaching at vmax may close per step
        (the methods whose step is not the contacts')."""
        return nm.impulse_move_fraction if self.hard else nm.subcycle_move_fraction

    def pair_text(self, nm, vmax, pair):
        """The stiffness part of a pair's derivation line."""
        if self.hard:
            return "hard cores (contact_method = impulse)"
        return (f"w0 = vmax/(overlap d) = {vmax:g}/({nm.contact_overlap:g} * "
                f"{pair['d']:.6g}) = {pair['w0']:.6g} 1/s")

    def dt_limit(self, nm, vmax, w0, d_min):
        """The longest time step the contacts allow."""
        if self.hard or self.subcycled:
            return self.move_fraction(nm) * d_min / vmax
        return nm.contact_w0_dt / w0

    def substeps(self, nm, dt, w0):
        """Contact substeps per step: enough that each is within the
        contacts' limit contact_w0_dt / w0 (1 but for subcycle)."""
        if not self.subcycled:
            return 1
        return max(1, math.ceil(dt * w0 / nm.contact_w0_dt * (1 - 1e-12)))

    def limit_text(self, nm, vmax, d_min):
        """How that limit reads in the derivation."""
        if self.hard or self.subcycled:
            name = "impulse" if self.hard else "subcycle"
            fraction = self.move_fraction(nm)
            return (f"contact ({name}) {fraction:g} d_min/vmax = "
                    f"{fraction:g} * {d_min:.6g}/{vmax:g}")
        return f"contact {nm.contact_w0_dt:g}/w0"

    def check_user_dt(self, nm, dt, vmax, w0, d_min, dt_rule):
        """Warnings on a time step the user gave; an error where the pair
        style would refuse it."""
        if self.hard or self.subcycled:
            if vmax * dt > 0.5 * d_min:
                return [f"numerics.dt = {dt:g}: pairs approaching at vmax close by "
                        f"{vmax * dt / d_min:.3g} d per step (> 0.5), collisions of "
                        "several elements within one step are resolved coarsely"]
            return []
        if w0 * dt > W0_DT_MAX:
            raise bad("numerics.dt", dt, f"too large: w0 dt = {w0 * dt:.3g} > "
                      f"{W0_DT_MAX} (contact unstable); the rule gives {dt_rule:.4g} s,"
                      f" allowed dt <= {W0_DT_MAX / w0:.4g} s")
        if w0 * dt > nm.warn_w0_dt:
            return [f"numerics.dt = {dt:g}: w0 dt = {w0 * dt:.3g} > "
                    f"{nm.warn_w0_dt:g}, contacts poorly resolved"]
        return []

    def stable_length(self, nm, d_min):
        """The distance a step may move an element at vmax / vmax_safety
        before the contacts are poorly resolved (the stop message's
        suggested time step uses it)."""
        if self.hard or self.subcycled:
            fraction = self.move_fraction(nm)
        else:
            fraction = nm.contact_w0_dt * nm.contact_overlap
        return fraction * d_min / nm.vmax_safety


CONTACT_METHODS = {m.name: m for m in (ContactMethod("spring", "hardcore/inelastic"),
                                       ContactMethod("impulse", "hardcore/impulse"),
                                       ContactMethod("subcycle", "hardcore/inelastic"))}


def contact_method(name):
    """The :class:`ContactMethod` named ``name`` (a validated scene value)."""
    return CONTACT_METHODS[name]
