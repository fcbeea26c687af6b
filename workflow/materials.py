"""Built-in material figures and the lattice derivations of docs/model.md sec. 1.

Equations (numbers as in docs/model.md, after Cordelli & Farinella):

(2) ``m = M / (Nx Ny Nz)``; for a block of density ``rho`` this is
    ``m = rho l0^3``.
(3) ``k = m (vs / l0)^2``.
(4) ``l0 = lx/Nx = ly/Ny = lz/Nz``.
(6) ``r0 / l0 = 0.5 sqrt(1 - Pbar/eps)``.
(7) ``lbar / l0 = 1 + lambda Tf``.
"""
from dataclasses import dataclass, field
import math

N_PER_CM2 = 1.0e4  # Pa per N/cm^2

#: Source of every figure in :data:`TABLE`.
TABLE_SOURCE = ("Cordelli & Farinella, 'Numerical simulation of fragmentation "
                "processes', as quoted in docs/model.md section 1")

#: Material figures: ``eps`` bulk modulus (Pa), ``lam`` linear thermal
#: dilatation (1/C), ``Tf`` melting temperature (C); None = not given there.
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
}

#: Default linear-compression pressure Pbar of eq. (6): 1e3 N/cm^2.
PBAR_DEFAULT = 1.0e3 * N_PER_CM2


def spring_constant(m, vs, l0):
    """Eq. (3): ``k = m (vs/l0)^2`` (N/m)."""
    return m * (vs / l0) ** 2


def sound_speed(m, k, l0):
    """Eq. (3) inverted: ``vs = l0 sqrt(k/m)`` (m/s)."""
    return l0 * math.sqrt(k / m)


def element_mass(rho, l0):
    """Eq. (2) with ``M = rho lx ly lz`` and eq. (4): ``m = rho l0^3`` (kg)."""
    return rho * l0 ** 3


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
    ``steps`` is the human-readable derivation, one line per value.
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

    @property
    def vs(self):
        return sound_speed(self.m, self.k, self.l0)

    def as_dict(self):
        return dict(m=self.m, k=self.k, l0=self.l0, r0=self.r0,
                    lbar=self.lbar, tau=self.tau, eta=self.eta, f=self.f,
                    vs=self.vs, derivation=list(self.steps))
