"""Built-in material figures and the lattice derivations of docs/model.md sec. 1.

Equations (numbers as in docs/model.md, after Cordelli & Farinella):

(2) ``m = M / (Nx Ny Nz)``; for a block of density ``rho`` this is
    ``m = rho l0^3`` (the volume of one site: ``l0^3/sqrt(2)`` on the fcc
    lattice).
(3) ``k = m (vs / l0)^2``.
(4) ``l0 = lx/Nx = ly/Ny = lz/Nz``.
(6) ``r0 / l0 = 0.5 sqrt(1 - Pbar/eps)``.
(7) ``lbar / l0 = 1 + lambda Tf``.
"""
from dataclasses import dataclass, field
import math

import numpy as np

from . import reproducible as exact

N_PER_CM2 = 1.0e4  # Pa per N/cm^2

#: Source of the figures of the entries without their own ``sources``.
TABLE_SOURCE = ("Cordelli & Farinella, 'Numerical simulation of fragmentation "
                "processes', as quoted in docs/model.md section 1")

CRC = "CRC Handbook of Chemistry and Physics (W. M. Haynes ed., 95th ed., 2014)"
CRC_SOUND = CRC + ", section 14, 'Speed of sound in various media', Table 1"
#: Public pages the figures below were checked against (docs/bodies.md,
#: "Sources of the built-in materials"); where only a secondary page was
#: readable, the source string says so.
URL_CRC_SOUND = "https://hbcp.chemnetbase.com/faces/documents/14_19/14_19_0001.xhtml"
URL_SOUND_COPY = ("https://rudywinoto.com/flow-measurement/flow-meters/type-flow-meters/"
                  "ultrasonic-flow-meter/sound-velocity-of-material/")
URL_FE_INFOBOX = "https://readerswhoknow.paneidoverse.com/wiki/Template:Infobox_iron"
URL_FE_DATA = "http://www.periodictable.com/Elements/026/data.html"
URL_ELASTIC = "https://en.wikipedia.org/wiki/Elastic_properties_of_the_elements_(data_page)"
URL_EXPANSION = ("http://en.m.wiki.x.io/wiki/"
                 "Thermal_expansion_coefficients_of_the_elements_(data_page)")
URL_DENSITY_CRC = "https://calqlata.com/Support/Elemental-Data.html"
URL_BA99 = "https://www.arxiv-vanity.com/papers/astro-ph/9907117/"
URL_PHANTOM = "https://github.com/danieljprice/phantom/blob/master/src/main/eos_tillotson.f90"
URL_MILUPH = ("https://github.com/christophmschaefer/miluphcuda/tree/master/"
              "material-config/material_data")
URL_GIZMO = "https://github.com/pfhopkins/gizmo/blob/master/solids/elastic_physics.cc"
URL_7740 = "http://finkenbeiner.com/borosilicateprop.php"
URL_7740_B = "https://pmoptics.com/corning_pyrex.html"
BA99 = ("Benz & Asphaug (1999), 'Catastrophic disruptions revisited', Icarus 142, 5-20 "
        "(astro-ph/9907117, " + URL_BA99 + ")")
BA99_TABLE = (BA99 + ", Table II (Tillotson parameters, cgs), as transcribed in Phantom "
              "(" + URL_PHANTOM + ") and miluphcuda (" + URL_MILUPH + "); Table II itself "
              "was not readable here")
BA99_MU = ("the shear modulus used with the Benz & Asphaug (1999) Tillotson parameters in "
           "miluphcuda (" + URL_MILUPH + ") and GIZMO (" + URL_GIZMO + "); not verified to "
           "be printed in the paper")
CORNING = "Corning Pyrex 7740 borosilicate glass data sheet (Corning Inc.)"
CORNING_SEEN = (CORNING + ", as republished at " + URL_7740 + "; Corning's own sheet was "
                "not readable here")

#: Material figures, SI: ``eps`` bulk modulus (Pa), ``lam`` linear thermal
#: dilatation (1/C), ``Tf`` melting temperature (C); None = not given there.
#: Entries with ``sources`` (one per figure) also give ``density`` (kg/m^3),
#: ``vs`` (longitudinal sound speed, m/s), ``E`` (Young's modulus, Pa) and
#: ``mu`` (shear modulus, Pa), used when the scene leaves them out; the
#: others are the source's (Cordelli & Farinella) and need ``density`` and
#: ``vs`` (or ``E``) in the scene (docs/model.md section 1.4).
TABLE = {
    "Al": dict(eps=1.3e7 * N_PER_CM2, lam=24e-6, Tf=660.0,
               note="aluminium"),
    "Fe": dict(eps=1.6e7 * N_PER_CM2, lam=11e-6, Tf=1539.0,
               note="iron; lambda is the figure quoted for steel"),
    "brass": dict(eps=1.0e7 * N_PER_CM2, lam=19e-6, Tf=None, note="brass"),
    "glass": dict(eps=0.5e7 * N_PER_CM2, lam=9e-6, Tf=None, note="glass"),
    "C_diamond": dict(eps=None, lam=1.2e-6, Tf=4027.0, note="diamond"),
    "C_graphite": dict(eps=None, lam=7.9e-6, Tf=None, note="graphite"),
    "Cu": dict(eps=None, lam=None, Tf=1083.0, note="copper"),
    "iron": dict(
        density=7874.0, vs=5950.0, E=211e9, eps=170e9, lam=11.8e-6, Tf=1538.0,
        note="iron (pure, alpha); sound speed of electrolytic iron",
        sources=dict(density="7.874 g/cm^3, pure iron near room temperature, as quoted at "
                             + URL_FE_INFOBOX + " and " + URL_FE_DATA + " (WebElements-type "
                             "data); the CRC column of " + URL_DENSITY_CRC + " gives 7870 "
                             "kg/m^3; not verified against the CRC 95th ed. itself",
                     vs=CRC_SOUND + " (iron, electrolytic: vl 5950 m/s; shear 3240 m/s, "
                                    "thin rod 5120 m/s), online edition " + URL_CRC_SOUND,
                     E="211 GPa, the WebElements (WEL) figure in " + URL_ELASTIC + " (its CRC "
                       "column has no figure for iron); not from the CRC",
                     eps="bulk modulus 170 GPa as quoted at " + URL_FE_INFOBOX + " and "
                         + URL_FE_DATA + " (WebElements-type data); not from the CRC",
                     lam="11.8e-6 /K near 25 C, the CRC figure as quoted in the CRC column of "
                         + URL_EXPANSION + " (and at " + URL_FE_INFOBOX + "); the CRC table "
                         "itself was not read",
                     Tf="melting point 1538 C (1811 K) as quoted at " + URL_FE_DATA + " and "
                        + URL_FE_INFOBOX + "; not verified against the CRC 95th ed. itself")),
    "basalt": dict(
        density=2700.0, vs=4593.0, eps=26.7e9, mu=22.7e9, lam=None, Tf=None,
        note="basalt as in impact simulations; vs = sqrt((eps + 4 mu/3)/density); "
             "no melting temperature or dilatation given: set lbar_over_l0 or a Weibull strength",
        sources=dict(density=BA99_TABLE + ": basalt rho0 = 2.7 g/cm^3",
                     eps=BA99_TABLE + ": basalt A = 2.67e11 dyn/cm^2 = 26.7 GPa",
                     mu=BA99_MU + ": basalt 2.27e11 dyn/cm^2 = 22.7 GPa",
                     vs="derived here: sqrt((A + 4 mu/3)/rho) = 4593.3 m/s from the "
                        "density, A and mu above")),
    "ice": dict(
        density=917.0, vs=3795.0, eps=9.47e9, mu=2.8e9, lam=None, Tf=0.0,
        note="water ice (Ih) as in impact simulations; vs = sqrt((eps + 4 mu/3)/density); "
             "eq. (7) gives lbar = l0 at Tf = 0 C: set lbar_over_l0 or a Weibull strength",
        sources=dict(density=BA99_TABLE + ": ice rho0 = 0.917 g/cm^3",
                     eps=BA99_TABLE + ": ice A = 9.47e10 dyn/cm^2 = 9.47 GPa",
                     mu=BA99_MU + ": ice 2.8e10 dyn/cm^2 = 2.8 GPa",
                     vs="derived here: sqrt((A + 4 mu/3)/rho) = 3794.5 m/s from the "
                        "density, A and mu above",
                     Tf="normal melting point of water ice, 0 C (273.15 K) at 1 atm; "
                        "not a figure of Benz & Asphaug (1999)")),
    "glass_pyrex": dict(
        density=2230.0, vs=5640.0, E=62.75e9, eps=34.86e9, lam=3.25e-6, Tf=821.0,
        note="borosilicate glass (Pyrex 7740); Tf is the softening point (a glass has no "
             "melting point); eps = E/(3 (1 - 2 nu)) with nu = 0.20",
        sources=dict(density=CORNING_SEEN + " (2.23 g/cm^3 at 20 C)",
                     vs=CRC_SOUND + " ('Glass, pyrex': vl 5640 m/s, listed with density "
                        "2.32 g/cm^3, so not necessarily code 7740), read in a copy of the "
                        "table, " + URL_SOUND_COPY + " (" + URL_CRC_SOUND + " was readable "
                        "only down to the metals)",
                     E="62.75 GPa (6.4e3 kgf/mm^2), not verified against the original: "
                       + URL_7740 + " gives 64 GPa, rounded, and G = 2.67e3 kgf/mm^2 with "
                       "Poisson's ratio 0.20, i.e. E = 2 (1 + nu) G = 62.8 GPa",
                     eps="derived here: E/(3 (1 - 2 nu)) = 62.75 GPa / 1.8 = 34.86 GPa, "
                         "nu = 0.20 from " + CORNING_SEEN,
                     lam=CORNING_SEEN + " (32.5e-7 /C, 0-300 C; also " + URL_7740_B + ")",
                     Tf=CORNING_SEEN + " (softening point 821 C; " + URL_7740_B
                        + " rounds it to 820 C)")),
}
for _row in TABLE.values():
    _row.setdefault("sources", {})

_TILL = [URL_PHANTOM, URL_MILUPH, URL_BA99]
_SECONDARY = "yes, against transcriptions (the paper's table was not readable)"
#: How each figure of the entries with ``sources`` was checked (rendered as
#: docs/bodies.md, "Sources of the built-in materials"): ``figure: (what the
#: page gives, pages, verdict)``.
CHECKED = {
    "iron": dict(
        density=("7.874 g/cm^3", [URL_FE_DATA, URL_FE_INFOBOX],
                 "value yes; source corrected: not seen in the CRC (7870 kg/m^3 in the CRC "
                 "column of " + URL_DENSITY_CRC + ")"),
        vs=("electrolytic iron: vl 5950 m/s (thin rod 5120)", [URL_CRC_SOUND], "yes"),
        E=("211 GPa in the WebElements column; the CRC column is empty for iron", [URL_ELASTIC],
           "value yes; source corrected: WebElements, not the CRC"),
        eps=("170 GPa", [URL_FE_DATA, URL_FE_INFOBOX],
             "value yes; source corrected: not seen in the CRC"),
        lam=("11.8e-6 /K in the CRC column", [URL_EXPANSION],
             "yes (the CRC table itself not read)"),
        Tf=("1538 C", [URL_FE_DATA, URL_FE_INFOBOX],
            "value yes; source corrected: the CRC table itself not read")),
    "basalt": dict(
        density=("rho0 = 2.7 g/cm^3", _TILL, _SECONDARY),
        eps=("A = 2.67e11 dyn/cm^2 = 26.7 GPa", _TILL, _SECONDARY),
        mu=("2.27e11 dyn/cm^2 = 22.7 GPa", [URL_MILUPH, URL_GIZMO],
            "value yes; source corrected: not confirmed to be in the paper"),
        vs=("sqrt((26.7 + 4/3 x 22.7) GPa / 2700 kg/m^3) = 4593.3 m/s", [], "yes (recomputed)")),
    "ice": dict(
        density=("rho0 = 0.917 g/cm^3", _TILL, _SECONDARY),
        eps=("A = 9.47e10 dyn/cm^2 = 9.47 GPa", _TILL, _SECONDARY),
        mu=("2.8e10 dyn/cm^2 = 2.8 GPa", [URL_MILUPH, URL_GIZMO],
            "value yes; source corrected: not confirmed to be in the paper"),
        vs=("sqrt((9.47 + 4/3 x 2.8) GPa / 917 kg/m^3) = 3794.5 m/s", [],
            "no: was 3794, rounds to 3795"),
        Tf=("0 C at 1 atm", [], "yes (a definition, not a figure of the paper)")),
    "glass_pyrex": dict(
        density=("2.23 g/cm^3 at 20 C", [URL_7740], "yes (Corning's own sheet not read)"),
        vs=("'Glass, pyrex': vl 5640 m/s, listed with density 2.32 g/cm^3", [URL_SOUND_COPY],
            "yes, in a copy of the CRC table (the CRC page was readable only down to the metals)"),
        E=("64 GPa (rounded); its G = 2.67e3 kgf/mm^2 and nu = 0.20 give 62.8 GPa", [URL_7740],
           "not verified: 62.75 GPa kept and marked so"),
        eps=("62.75 GPa / (3 (1 - 2 x 0.20)) = 34.86 GPa", [], "no: was 34.9 GPa, now 34.86"),
        lam=("32.5e-7 /C, 0-300 C", [URL_7740, URL_7740_B], "yes"),
        Tf=("softening point 821 C (820 C at the second page)", [URL_7740, URL_7740_B],
            "no: was 820 C, now 821 C")),
}

#: Default linear-compression pressure Pbar of eq. (6): 1e3 N/cm^2.
PBAR_DEFAULT = 1.0e3 * N_PER_CM2

#: Warnings when a derived value lands near the edge of the valid lattice
#: (docs/decisions.md 5.2.30): a hard-core radius within this fraction of
#: ``l0/2`` (neighbouring cores nearly touch at rest).
CORE_EDGE = 0.01


def spring_constant(m, vs, l0):
    """Eq. (3): ``k = m (vs/l0)^2`` (N/m)."""
    return m * exact.square(vs / l0)


def sound_speed(m, k, l0):
    """Eq. (3) inverted: ``vs = l0 sqrt(k/m)`` (m/s)."""
    return l0 * math.sqrt(k / m)


def element_mass(rho, l0, lattice="sc"):
    """Eq. (2) with ``M = rho V``: the mass of one site's volume, ``m = rho
    l0^3`` (sc, eq. (4)) or ``rho l0^3 / sqrt(2)`` (fcc: 4 sites per cubic
    cell of edge ``sqrt(2) l0``), kg."""
    if lattice == "sc":
        return rho * exact.cube(l0)
    return rho * exact.cube(l0) / math.sqrt(2.0)


def spring_from_modulus(E, l0, lattice="sc"):
    """Spring constant giving the lattice the Young's modulus ``E`` along a
    cube axis (docs/decisions.md 5.2.26): sc ``k = E l0`` (C11 = k/l0, C12 =
    0); fcc ``k = 3 a E / 4 = (3 sqrt(2)/4) E l0`` (C11 = 2k/a, C12 = C44 =
    k/a, E[100] = 4k/(3a), a = sqrt(2) l0)."""
    if lattice == "sc":
        return E * l0
    return 0.75 * math.sqrt(2.0) * E * l0


def lattice_moduli(k, l0, lattice="sc"):
    """Elastic constants (Pa) of the lattice with nearest-neighbour springs
    ``k``: ``C11, C12, C44`` and the bulk modulus ``(C11 + 2 C12)/3``."""
    if lattice == "sc":
        c11, c12, c44 = k / l0, 0.0, 0.0
    else:
        a = math.sqrt(2.0) * l0
        c11, c12, c44 = 2 * k / a, k / a, k / a
    return dict(C11=c11, C12=c12, C44=c44, K=(c11 + 2 * c12) / 3)


def weibull_breakup_strains(scale, modulus, ntypes):
    """The breakup strains ``lbar/l0 - 1`` of ``ntypes`` equally probable
    bond types approximating a Weibull distribution ``P(strain < e) = 1 -
    exp(-(e/scale)^modulus)``: the quantiles at the mid-probabilities
    ``(q + 1/2)/ntypes`` (docs/decisions.md 5.2.29)."""
    p = (0.5 + np.arange(ntypes)) / ntypes
    return scale * exact.power(-exact.log1p(-p), 1.0 / modulus)


def interface_bond(a, b):
    """Coefficients of a bond across an interface between materials ``a``
    and ``b`` (same ``l0``; docs/decisions.md 5.2.28): the two half-springs in
    series, ``k = 2 ka kb/(ka + kb)``; it breaks when either half reaches
    its own breakup strain, ``lbar - l0 = min(ea (ka + kb)/(2 kb), eb (ka +
    kb)/(2 ka)) l0`` with ``e = lbar/l0 - 1``; damping rates averaged,
    ``1/tau = (1/tau_a + 1/tau_b)/2`` (``tau = 0``: no damping, rate 0);
    ``f = min(fa, fb)``. For ``a = b`` these are ``a``'s own figures.
    Returns ``dict(k, l0, lbar, tau, f)``."""
    ka, kb = a.k, b.k
    k = 2 * ka * kb / (ka + kb)
    ea, eb = a.lbar / a.l0 - 1, b.lbar / b.l0 - 1
    strain = min(ea * (ka + kb) / (2 * kb), eb * (ka + kb) / (2 * ka))
    rate = 0.5 * ((1 / a.tau if a.tau > 0 else 0.0) + (1 / b.tau if b.tau > 0 else 0.0))
    return dict(k=k, l0=a.l0, lbar=a.l0 * (1 + strain), tau=1 / rate if rate > 0 else 0.0,
                f=min(a.f, b.f))


def core_ratio(pbar, eps):
    """Eq. (6): ``r0/l0 = 0.5 sqrt(1 - Pbar/eps)``."""
    if not pbar < eps:
        raise ValueError(f"eq. (6) needs Pbar < eps, got Pbar={pbar}, eps={eps}")
    return 0.5 * math.sqrt(1.0 - pbar / eps)


def breakup_ratio(lam, tf):
    """Eq. (7): ``lbar/l0 = 1 + lambda Tf`` (Tf in degrees C)."""
    return 1.0 + lam * tf


def pair_damping_tau(q, k, m):
    """Damping time from a quality factor: ``tau = 2 Q / omega`` with
    ``omega = sqrt(k / m_red)``, ``m_red = m/2`` (amplitude ~ exp(-t/tau))."""
    return 2.0 * q / math.sqrt(2.0 * k / m)


@dataclass
class Material:
    """The lattice parameters of one material, SI.

    ``m`` element mass (kg), ``k`` spring constant (N/m), ``l0`` spacing (m),
    ``r0`` hard-core radius (m), ``lbar`` breakup length (m), ``tau`` damping
    time (s, 0 = none), ``eta`` restitution, ``f`` neighbour weakening.
    ``steps`` is the human-readable derivation, one line per value;
    ``lattice`` ('sc' or 'fcc') the lattice of the bodies using it,
    ``site_volume`` (m^3) the volume of one element; ``weibull`` None or
    ``dict(modulus, scale, types)`` (breakup strains drawn per bond);
    ``warnings`` values at the edge of the valid range.
    """
    name: str
    m: float
    k: float
    l0: float
    r0: float
    lbar: float
    tau: float
    eta: float
    f: float
    steps: list = field(default_factory=list)
    lattice: str = "sc"
    site_volume: float | None = None
    weibull: dict | None = None
    warnings: list = field(default_factory=list)

    @property
    def vs(self):
        return sound_speed(self.m, self.k, self.l0)

    def as_dict(self):
        return dict(m=self.m, k=self.k, l0=self.l0, r0=self.r0,
                    lbar=self.lbar, tau=self.tau, eta=self.eta, f=self.f,
                    vs=self.vs, lattice=self.lattice, site_volume=self.site_volume,
                    weibull=self.weibull, warnings=list(self.warnings),
                    derivation=list(self.steps))
