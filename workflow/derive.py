"""Derived lattice parameters of every material (docs/model.md eqs. (2)-(7)).

Each value carries its derivation as text, saved as ``derivation.txt`` in the
run directory so that a user can check it by hand.
"""
import math

from .errors import SceneError, bad
from .materials import (TABLE, TABLE_SOURCE, PBAR_DEFAULT, Material,
                        breakup_ratio, core_ratio, element_mass,
                        pair_damping_tau, sound_speed, spring_constant)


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


def _from_table(spec):
    path = f"materials.{spec.name}"
    v = spec.values
    row = TABLE[v["table"]]
    steps = [f"material {spec.name}: table entry {v['table']!r} "
             f"({row['note']}; {TABLE_SOURCE})"]
    rho, vs, l0 = v["density"], v["vs"], v["l0"]
    m = element_mass(rho, l0)
    steps.append(f"(2),(4) m = rho l0^3 = {rho:g} * {l0:g}^3 = {m:.6g} kg")
    k = spring_constant(m, vs, l0)
    steps.append(f"(3) k = m (vs/l0)^2 = {m:.6g} * ({vs:g}/{l0:g})^2 = {k:.6g} N/m")

    if "r0_over_l0" in v:
        ratio = v["r0_over_l0"]
        steps.append(f"(6) r0/l0 = {ratio:g} (given by r0_over_l0)")
        eps = v.get("eps", row["eps"])
        if eps is not None:
            pbar = v.get("Pbar", PBAR_DEFAULT)
            if pbar < eps:
                steps.append(f"    eq. (6) would give 0.5 sqrt(1 - {pbar:g}/{eps:g})"
                             f" = {core_ratio(pbar, eps):.6g}")
    else:
        eps = v.get("eps", row["eps"])
        if eps is None:
            raise SceneError(f"{path}: table entry {v['table']!r} has no eps; "
                             "give eps (Pa) or r0_over_l0")
        pbar = v.get("Pbar", PBAR_DEFAULT)
        if not pbar < eps:
            raise bad(f"{path}.Pbar", pbar, f"must be < eps = {eps:g} Pa for eq. (6)")
        ratio = core_ratio(pbar, eps)
        steps.append(f"(6) r0/l0 = 0.5 sqrt(1 - Pbar/eps) = 0.5 sqrt(1 - "
                     f"{pbar:g}/{eps:g}) = {ratio:.6g}")
    r0 = ratio * l0
    steps.append(f"    r0 = {ratio:.6g} * {l0:g} = {r0:.6g} m")

    lam = v.get("lambda", row["lam"])
    tf = v.get("Tf", row["Tf"])
    if "lbar_over_l0" in v:
        bratio = v["lbar_over_l0"]
        steps.append(f"(7) lbar/l0 = {bratio:g} (given by lbar_over_l0)")
        if lam is not None and tf is not None:
            steps.append(f"    eq. (7) would give 1 + {lam:g} * {tf:g} = "
                         f"{breakup_ratio(lam, tf):.6g}")
    else:
        if lam is None or tf is None:
            raise SceneError(f"{path}: table entry {v['table']!r} lacks "
                             f"{'lambda' if lam is None else 'Tf'}; give it, "
                             "or lbar_over_l0")
        bratio = breakup_ratio(lam, tf)
        steps.append(f"(7) lbar/l0 = 1 + lambda Tf = 1 + {lam:g} * {tf:g} = {bratio:.6g}")
    lbar = bratio * l0
    steps.append(f"    lbar = {bratio:.6g} * {l0:g} = {lbar:.6g} m")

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
    steps.append(f"eta = {v['eta']:g}, f = {v['f']:g}")
    return Material(spec.name, m=m, k=k, l0=l0, r0=r0, lbar=lbar, tau=tau,
                    eta=v["eta"], f=v["f"], steps=steps)


def _direct(spec):
    v = spec.values
    mat = Material(spec.name, **{k: v[k] for k in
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


def derive_material(spec):
    """A :class:`~workflow.materials.Material` from a validated
    :class:`~workflow.scene.MaterialSpec`; raises SceneError if the result
    is not a valid lattice (``r0 >= l0/2``, ``lbar <= l0``)."""
    try:
        mat = _from_table(spec) if spec.mode == "table" else _direct(spec)
    except (OverflowError, ZeroDivisionError):
        given = ", ".join(f"{k} = {v!r}" for k, v in spec.values.items()
                          if isinstance(v, (int, float)) and not isinstance(v, bool))
        raise SceneError(f"materials.{spec.name}: the derived parameters overflow or divide "
                         f"by zero for the values given ({given})") from None
    _check_finite(spec, mat)
    _check_lattice(spec, mat)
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
    """Derived materials of a scene, by name (only those used by a body)."""
    used = {b.material for b in scene.bodies.values()}
    return {n: derive_material(s) for n, s in scene.materials.items() if n in used}
