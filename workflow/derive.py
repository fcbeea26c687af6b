"""Derived lattice parameters of every material (docs/model.md eqs. (2)-(7)).

Each value carries its derivation as text, saved as ``derivation.txt`` in the
run directory so that a user can check it by hand.
"""
import math

from . import reproducible as exact
from .errors import SceneError, bad
from .lattice import site_volume
from .materials import (CORE_EDGE, TABLE, TABLE_SOURCE, PBAR_DEFAULT, Material,
                        breakup_ratio, core_ratio, element_mass, lattice_moduli,
                        pair_damping_tau, sound_speed, spring_constant,
                        spring_from_modulus, weibull_breakup_strains)
from .scene import lattices

#: Bond types of a Weibull strength distribution unless ``weibull_types``.
WEIBULL_TYPES_DEFAULT = 32


def _check_lattice(spec, mat):
    """The checks every material passes, whichever way it was given; the
    message names the key the user wrote (or the equation used)."""
    path = f"materials.{spec.name}"
    if spec.mode == "direct":
        if not mat.r0 < 0.5 * mat.l0:
            raise bad(f"{path}.r0", mat.r0, f"must be < l0/2 = {0.5 * mat.l0:g} m "
                      "(hard cores of neighbours would overlap at rest)")
        if not mat.lbar > mat.l0:
            raise bad(f"{path}.lbar", mat.lbar, f"must be > l0 = {mat.l0:g} m "
                      "(bonds would break at rest)")
        return
    r, b = mat.r0 / mat.l0, mat.lbar / mat.l0
    if not r < 0.5:
        key = "r0_over_l0" if "r0_over_l0" in spec.values else "r0_over_l0 (eq. 6)"
        raise bad(f"{path}.{key}", r, "must be < 0.5 (hard cores of "
                  "neighbours would overlap at rest)")
    if not b > 1.0:
        key = "lbar_over_l0" if "lbar_over_l0" in spec.values else "lbar_over_l0 (eq. 7)"
        raise bad(f"{path}.{key}", b, "must be > 1 (bonds would break at rest)")


def _from_table(spec, lattice="sc"):
    """A material from its table entry and the scene's values, equation by
    equation (docs/model.md), the derivation in its ``steps``."""
    d = _TableDerivation(spec)
    v = d.v
    l0 = v["l0"]
    m, k, vs = d.mass_and_spring(l0, lattice)
    ratio = d.core_ratio()
    r0 = ratio * l0
    d.steps.append(f"    r0 = {ratio:.6g} * {l0:g} = {r0:.6g} m")
    bratio = d.breakup_ratio()
    lbar = bratio * l0
    d.steps.append(f"    lbar = {bratio:.6g} * {l0:g} = {lbar:.6g} m")
    tau = d.damping(l0, vs, k, m)
    d.steps.append(f"eta = {v['eta']:g}, f = {v['f']:g}")
    return Material(spec.name, m=m, k=k, l0=l0, r0=r0, lbar=lbar, tau=tau,
                    eta=v["eta"], f=v["f"], steps=d.steps, lattice=lattice)


class _TableDerivation:
    """The derivation of a table material under way: the scene's values
    ``v``, the table's ``row``, and the ``steps`` written so far (each
    method appends its equations' own)."""

    def __init__(self, spec):
        self.path = f"materials.{spec.name}"
        self.v = spec.values
        self.row = TABLE[self.v["table"]]
        self.src = self.row["sources"]
        self.steps = [f"material {spec.name}: table entry {self.v['table']!r} "
                      f"({self.row['note']}; {'sources below' if self.src else TABLE_SOURCE})"]

    def figure(self, key, label):
        """A figure from the scene, else the table (with its source)."""
        if key in self.v:
            return self.v[key]
        value = self.row.get(key)
        if value is not None and key in self.src:
            self.steps.append(f"    {label} = {value:g} from the table: {self.src[key]}")
        return value

    def mass_and_spring(self, l0, lattice):
        """Element mass, spring constant and sound speed ``(m, k, vs)``:
        eqs. (2)-(4), from E or from vs."""
        v, steps = self.v, self.steps
        rho = self.figure("density", "density")
        m = element_mass(rho, l0, lattice)
        if lattice == "sc":
            steps.append(f"(2),(4) m = rho l0^3 = {rho:g} * {l0:g}^3 = {m:.6g} kg")
        else:
            steps.append(f"(2) fcc: m = rho l0^3 / sqrt(2) (4 sites per cubic cell of edge sqrt(2) l0)"
                         f" = {rho:g} * {l0:g}^3 / sqrt(2) = {m:.6g} kg")
        if "E" in v or ("vs" not in v and self.row.get("vs") is None):
            E = self.figure("E", "E")
            k = spring_from_modulus(E, l0, lattice)
            vs = sound_speed(m, k, l0)
            if lattice == "sc":
                steps.append(f"k = E l0 (sc: C11 = k/l0 = E) = {E:g} * {l0:g} = {k:.6g} N/m; "
                             f"(3) vs = l0 sqrt(k/m) = {vs:.6g} m/s")
            else:
                steps.append(f"k = (3 sqrt(2)/4) E l0 (fcc: E[100] = 4k/(3a), a = sqrt(2) l0) = "
                             f"{k:.6g} N/m; (3) vs = l0 sqrt(k/m) = {vs:.6g} m/s")
        else:
            vs = self.figure("vs", "vs")
            k = spring_constant(m, vs, l0)
            steps.append(f"(3) k = m (vs/l0)^2 = {m:.6g} * ({vs:g}/{l0:g})^2 = {k:.6g} N/m")
        if lattice == "fcc":
            mod = lattice_moduli(k, l0, lattice)
            steps.append(f"    fcc moduli: C11 = 2k/a = {mod['C11']:.4g} Pa, C12 = C44 = k/a = "
                         f"{mod['C12']:.4g} Pa, bulk (C11 + 2 C12)/3 = {mod['K']:.4g} Pa; "
                         f"vs = sqrt(C11/rho) along a cube axis")
        return m, k, vs

    def core_ratio(self):
        """r0/l0: given, or eq. (6) from Pbar and eps."""
        v, steps = self.v, self.steps
        if "r0_over_l0" in v:
            ratio = v["r0_over_l0"]
            steps.append(f"(6) r0/l0 = {ratio:g} (given by r0_over_l0)")
            eps = self.figure("eps", "eps")
            if eps is not None:
                pbar = v.get("Pbar", PBAR_DEFAULT)
                if pbar < eps:
                    steps.append(f"    eq. (6) would give 0.5 sqrt(1 - {pbar:g}/{eps:g})"
                                 f" = {core_ratio(pbar, eps):.6g}")
            return ratio
        eps = self.figure("eps", "eps")
        if eps is None:
            raise SceneError(f"{self.path}: table entry {v['table']!r} has no eps; "
                             "give eps (Pa) or r0_over_l0")
        pbar = v.get("Pbar", PBAR_DEFAULT)
        if not pbar < eps:
            raise bad(f"{self.path}.Pbar", pbar, f"must be < eps = {eps:g} Pa for eq. (6)")
        ratio = core_ratio(pbar, eps)
        steps.append(f"(6) r0/l0 = 0.5 sqrt(1 - Pbar/eps) = 0.5 sqrt(1 - "
                     f"{pbar:g}/{eps:g}) = {ratio:.6g}")
        return ratio

    def breakup_ratio(self):
        """lbar/l0: given, or eq. (7) from lambda and Tf."""
        v, row, steps = self.v, self.row, self.steps
        lam = v["lambda"] if "lambda" in v else row["lam"]
        tf = self.figure("Tf", "Tf")
        if "lambda" not in v and row["lam"] is not None and "lam" in self.src:
            steps.append(f"    lambda = {row['lam']:g} from the table: {self.src['lam']}")
        if "lbar_over_l0" in v:
            bratio = v["lbar_over_l0"]
            steps.append(f"(7) lbar/l0 = {bratio:g} (given by lbar_over_l0)")
            if lam is not None and tf is not None:
                steps.append(f"    eq. (7) would give 1 + {lam:g} * {tf:g} = "
                             f"{breakup_ratio(lam, tf):.6g}")
            return bratio
        if tf == 0 and lam is None:    # eq. (7) gives 1 whatever lambda (ice: Tf = 0 C)
            lam = 0.0
        if lam is None or tf is None:
            raise SceneError(f"{self.path}: table entry {v['table']!r} lacks "
                             f"{'lambda' if lam is None else 'Tf'}; give it, "
                             "or lbar_over_l0")
        bratio = breakup_ratio(lam, tf)
        steps.append(f"(7) lbar/l0 = 1 + lambda Tf = 1 + {lam:g} * {tf:g} = {bratio:.6g}")
        return bratio

    def damping(self, l0, vs, k, m):
        """The damping time tau: given, in units of l0/vs, or from the
        quality factor Q."""
        v, steps = self.v, self.steps
        if "tau" in v:
            tau = v["tau"]
            steps.append(f"tau = {tau:g} s (given)")
        elif "tau_over_l0_vs" in v:
            tau = v["tau_over_l0_vs"] * l0 / vs
            steps.append(f"tau = {v['tau_over_l0_vs']:g} l0/vs = {v['tau_over_l0_vs']:g}"
                         f" * {l0:g}/{vs:g} = {tau:.6g} s")
        else:
            tau = pair_damping_tau(v["Q"], k, m)
            steps.append(f"tau = 2 Q / sqrt(2k/m) = 2 * {v['Q']:g} / sqrt(2 * {k:.6g}"
                         f" / {m:.6g}) = {tau:.6g} s")
        return tau


def _direct(spec, lattice="sc"):
    v = spec.values
    mat = Material(spec.name, lattice=lattice, **{k: v[k] for k in
                                                  ("m", "k", "l0", "r0", "lbar", "tau", "eta", "f")})
    mat.steps = [
        f"material {spec.name}: given directly",
        f"m = {mat.m:g} kg, k = {mat.k:g} N/m, l0 = {mat.l0:g} m",
        f"(3) vs = l0 sqrt(k/m) = {sound_speed(mat.m, mat.k, mat.l0):.6g} m/s",
        f"r0 = {mat.r0:g} m (r0/l0 = {mat.r0 / mat.l0:.6g}), "
        f"lbar = {mat.lbar:g} m (lbar/l0 = {mat.lbar / mat.l0:.6g})",
        f"tau = {mat.tau:g} s, eta = {mat.eta:g}, f = {mat.f:g}",
    ]
    return mat


def _weibull(spec, mat):
    """The Weibull strength distribution of a material, if asked for."""
    v = spec.values
    if "weibull_modulus" not in v:
        return
    scale = v.get("weibull_scale", mat.lbar / mat.l0 - 1)
    types = v.get("weibull_types", WEIBULL_TYPES_DEFAULT)
    mat.weibull = dict(modulus=v["weibull_modulus"], scale=scale, types=types)
    e = weibull_breakup_strains(scale, v["weibull_modulus"], types)
    mat.steps.append(
        f"Weibull strengths: breakup strain lbar/l0 - 1 of each bond drawn from P(< e) = 1 - "
        f"exp(-(e/{scale:.6g})^{v['weibull_modulus']:g}) ({'weibull_scale' if 'weibull_scale' in v else 'scale = the breakup strain above'}),"
        f" as {types} equally likely bond types at the mid-quantiles: strains {e[0]:.4g} to {e[-1]:.4g}"
        f" (median {scale * exact.power(exact.log(2.0), 1 / v['weibull_modulus']):.4g})")


def _edge_warnings(spec, mat):
    """Derived values near the edge of the valid range (docs/decisions.md 5.2.30)."""
    path = f"materials.{spec.name}"
    ratio = mat.r0 / mat.l0
    if ratio > 0.5 * (1 - CORE_EDGE):
        key = "r0" if spec.mode == "direct" else (
            "r0_over_l0" if "r0_over_l0" in spec.values else "r0_over_l0 (eq. 6)")
        mat.warnings.append(
            f"{path}.{key}: r0/l0 = {ratio:.6g} is within {CORE_EDGE:.0%} of 0.5: the hard cores "
            "of neighbours nearly touch at rest, so the lattice stiffens almost at once under "
            "compression (an impact barely breaks it); the reference case uses r0_over_l0 = 0.45 "
            "(docs/decisions.md 5.2.30)")
    runaway = exact.cbrt(mat.l0 / mat.lbar)
    if mat.f < 1 and mat.f < runaway:
        mat.warnings.append(
            f"{path}.f = {mat.f:g}: below (l0/lbar)^(1/3) = {runaway:.6g}: three breaks next to a "
            "bond break it at rest, a chain reaction through the body (docs/decisions.md 5.2.5)")


def derive_material(spec, lattice="sc"):
    """A :class:`~workflow.materials.Material` from a validated
    :class:`~workflow.scene.MaterialSpec` for bodies on ``lattice``; raises
    SceneError if the result is not a valid lattice (``r0 >= l0/2``,
    ``lbar <= l0``); values near an edge are in its ``warnings``."""
    try:
        mat = _from_table(spec, lattice) if spec.mode == "table" else _direct(spec, lattice)
    except (OverflowError, ZeroDivisionError):
        given = ", ".join(f"{k} = {v!r}" for k, v in spec.values.items()
                          if isinstance(v, (int, float)) and not isinstance(v, bool))
        raise SceneError(f"materials.{spec.name}: the derived parameters overflow or divide "
                         f"by zero for the values given ({given})") from None
    _check_finite(spec, mat)
    _check_lattice(spec, mat)
    mat.site_volume = site_volume(lattice, mat.l0)
    _weibull(spec, mat)
    _edge_warnings(spec, mat)
    return mat


def _check_finite(spec, mat):
    """Every derived value a finite number (positive, tau >= 0): extreme but
    finite inputs (vs = 1e300, l0 = 1e-300) overflow or underflow here."""
    path = f"materials.{spec.name}"
    values = dict(m=mat.m, k=mat.k, l0=mat.l0, r0=mat.r0, lbar=mat.lbar, tau=mat.tau,
                  vs=sound_speed(mat.m, mat.k, mat.l0) if mat.m > 0 else float("nan"))
    for key, value in values.items():
        ok = math.isfinite(value) and (value >= 0 if key == "tau" else value > 0)
        # the lattice's own scale: a km-sized element or an attometre one is a
        # typo, and values near the ends of double precision lose their digits
        if ok and key in ("l0", "r0", "lbar"):
            ok = 1e-12 <= value <= 1e4
        elif ok and key in ("m", "k", "vs"):
            ok = 1e-100 <= value <= 1e100
        if not ok:
            given = ", ".join(f"{k} = {v!r}" for k, v in spec.values.items()
                              if isinstance(v, (int, float)) and not isinstance(v, bool))
            raise SceneError(f"{path}: derived {key} = {value!r} is out of range "
                             f"(lengths 1e-12 to 1e4 m, m, k and vs 1e-100 to 1e100, all finite and > 0) "
                             f"for the values given ({given})")


def derive_materials(scene):
    """Derived materials of a scene, by name (only those used by a body or
    a layer), each for the lattice of the bodies using it."""
    used = lattices(scene)
    return {n: derive_material(s, used[n]) for n, s in scene.materials.items() if n in used}
