"""A validated in-memory system: elements and bonds, kept apart from writers.

Modelled on ``lammpsio.Snapshot``: arrays are checked for shape and type when
they are set, so that a writer never sees an inconsistent system.
"""
import numpy as np

from . import reproducible as exact


class Snapshot:
    """Elements (point masses with hard cores) and the bonds between them.

    Parameters
    ----------
    positions : (N, 3) float array, m
    velocities : (N, 3) float array, m/s (zeros if omitted)
    types : (N,) int array, atom types 1..ntypes
    masses : (N,) float array, kg (> 0)
    bodies : (N,) int array, body (molecule) id 1..nbodies
    bonds : (Nb, 2) int array of 0-based element indices, i != j
    bond_types : (Nb,) int array, bond types 1..nbondtypes

    Atom ids in files are ``index + 1``.
    """

    def __init__(self, positions, types, masses, bodies=None, velocities=None,
                 bonds=None, bond_types=None):
        self.positions = positions
        n = self.N
        self.types = types
        self.masses = masses
        self.bodies = np.ones(n, dtype=int) if bodies is None else bodies
        self.velocities = np.zeros((n, 3)) if velocities is None else velocities
        self.bonds = np.zeros((0, 2), dtype=int) if bonds is None else bonds
        self.bond_types = (np.ones(len(self.bonds), dtype=int)
                           if bond_types is None else bond_types)

    # ---------------------------------------------------------- per element
    @property
    def N(self):
        return len(self._positions)

    @property
    def positions(self):
        return self._positions

    @positions.setter
    def positions(self, value):
        value = np.array(value, dtype=float)
        if value.ndim != 2 or value.shape[1] != 3:
            raise ValueError(f"positions must be an N x 3 array, got shape {value.shape}")
        if not np.all(np.isfinite(value)):
            raise ValueError("positions must be finite")
        self._positions = value

    @property
    def velocities(self):
        return self._velocities

    @velocities.setter
    def velocities(self, value):
        value = np.array(value, dtype=float)
        if value.shape != (self.N, 3):
            raise ValueError(f"velocities must be an N x 3 array with N = {self.N}, "
                             f"got shape {value.shape}")
        if not np.all(np.isfinite(value)):
            raise ValueError("velocities must be finite")
        self._velocities = value

    def _ints(self, name, value, length, lo=1):
        value = np.asarray(value)
        if value.shape != (length,):
            raise ValueError(f"{name} must be an array of length {length}, "
                             f"got shape {value.shape}")
        if length and (not np.issubdtype(value.dtype, np.integer) or value.min() < lo):
            raise ValueError(f"{name} must be integers >= {lo}")
        return value.astype(int)

    @property
    def types(self):
        return self._types

    @types.setter
    def types(self, value):
        self._types = self._ints("types", value, self.N)

    @property
    def bodies(self):
        return self._bodies

    @bodies.setter
    def bodies(self, value):
        self._bodies = self._ints("bodies", value, self.N)

    @property
    def masses(self):
        return self._masses

    @masses.setter
    def masses(self, value):
        value = np.array(value, dtype=float)
        if value.shape != (self.N,):
            raise ValueError(f"masses must be an array of length {self.N}, "
                             f"got shape {value.shape}")
        if not np.all(value > 0):
            raise ValueError("masses must be > 0")
        self._masses = value

    # ---------------------------------------------------------- bonds
    @property
    def bonds(self):
        return self._bonds

    @bonds.setter
    def bonds(self, value):
        value = np.asarray(value)
        if value.size == 0:
            value = np.zeros((0, 2), dtype=int)
        if value.ndim != 2 or value.shape[1] != 2:
            raise ValueError(f"bonds must be an Nb x 2 array, got shape {value.shape}")
        if not np.issubdtype(value.dtype, np.integer):
            raise ValueError("bonds must hold integer element indices")
        if len(value) and (value.min() < 0 or value.max() >= self.N):
            raise ValueError(f"bonds must index elements 0..{self.N - 1}")
        if np.any(value[:, 0] == value[:, 1]):
            raise ValueError("bonds must join two different elements")
        self._bonds = value.astype(int)
        if hasattr(self, "_bond_types") and len(self._bond_types) != len(value):
            self._bond_types = np.ones(len(value), dtype=int)

    @property
    def bond_types(self):
        return self._bond_types

    @bond_types.setter
    def bond_types(self, value):
        self._bond_types = self._ints("bond_types", value, len(self._bonds))

    # ---------------------------------------------------------- derived
    @property
    def ntypes(self):
        return int(self.types.max()) if self.N else 0

    @property
    def nbondtypes(self):
        return int(self.bond_types.max()) if len(self.bond_types) else 0

    def type_masses(self):
        """Mass of each type 1..ntypes (LAMMPS per-type masses); raises if
        elements of one type have different masses."""
        out = {}
        for t in range(1, self.ntypes + 1):
            m = self.masses[self.types == t]
            if len(m) == 0:
                raise ValueError(f"atom type {t} has no elements")
            if not np.allclose(m, m[0], rtol=1e-12, atol=0):
                raise ValueError(f"elements of type {t} have different masses")
            out[t] = float(m[0])
        return out

    def total_mass(self):
        return exact.total(self.masses)

    # exact sums: these reach the data file through to_com_frame, and a BLAS
    # reduction would round them by CPU (workflow/reproducible.py)
    def center_of_mass(self):
        return exact.weighted_sum(self.masses, self.positions) / self.total_mass()

    def momentum(self):
        return exact.weighted_sum(self.masses, self.velocities)

    def kinetic_energy(self):
        return 0.5 * exact.total(self.masses * exact.squared_norms(self.velocities))

    def bond_lengths(self):
        d = self.positions[self.bonds[:, 0]] - self.positions[self.bonds[:, 1]]
        return exact.row_norms(d)

    def to_com_frame(self):
        """Shift to the centre-of-mass frame: COM at the origin, zero momentum."""
        self.positions = self.positions - self.center_of_mass()
        self.velocities = self.velocities - self.momentum() / self.total_mass()
        return self
