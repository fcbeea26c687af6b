"""Derivations of docs/model.md eqs. (2)-(7) and the reference case's numbers."""
import math
from pathlib import Path
import tomllib

import pytest

from workflow.derive import derive_material, derive_materials
from workflow.materials import (TABLE, breakup_ratio, core_ratio, element_mass,
                                spring_constant, sound_speed)
from workflow.rundir import plan
from workflow.scene import MaterialSpec, load_scene

INPUTS = Path(__file__).resolve().parent.parent / "inputs"


def test_reference_spring_constant():
    # docs/model.md sec. 3: m = 0.0216 kg, vs = 2.5 km/s, l0 = 0.02 m -> 3.375e8 N/m
    assert spring_constant(0.0216, 2500.0, 0.02) == pytest.approx(3.375e8, rel=1e-12)
    assert sound_speed(0.0216, 3.375e8, 0.02) == pytest.approx(2500.0, rel=1e-12)
    assert element_mass(2700.0, 0.02) == pytest.approx(0.0216, rel=1e-12)


@pytest.mark.parametrize("name", [n for n, r in TABLE.items() if r["eps"]])
def test_eq6_table_materials(name):
    eps = TABLE[name]["eps"]
    want = 0.5 * math.sqrt(1 - 1e7 / eps)
    assert core_ratio(1e7, eps) == pytest.approx(want, rel=1e-14)
    assert 0.49 < core_ratio(1e7, eps) < 0.5


@pytest.mark.parametrize("name,want", [("Al", 1 + 24e-6 * 660),
                                       ("Fe", 1 + 11e-6 * 1539),
                                       ("C_diamond", 1 + 1.2e-6 * 4027)])
def test_eq7_table_materials(name, want):
    row = TABLE[name]
    assert breakup_ratio(row["lam"], row["Tf"]) == pytest.approx(want, rel=1e-14)


def test_table_units():
    # eps quoted in N/cm^2, stored in Pa
    assert TABLE["Al"]["eps"] == pytest.approx(1.3e11)
    assert TABLE["glass"]["eps"] == pytest.approx(0.5e11)


def test_table_material_from_equations():
    spec = MaterialSpec("al", "table", dict(table="Al", density=2700.0, vs=2500.0,
                                            l0=0.02, eta=0.2, f=1.0, Q=1000.0))
    mat = derive_material(spec)
    assert mat.r0 / mat.l0 == pytest.approx(0.5 * math.sqrt(1 - 1e7 / 1.3e11))
    assert mat.lbar / mat.l0 == pytest.approx(1 + 24e-6 * 660)
    assert mat.tau == pytest.approx(2 * 1000.0 / math.sqrt(2 * mat.k / mat.m))
    assert any(s.startswith("(6)") for s in mat.steps)
    assert any(s.startswith("(7)") for s in mat.steps)


def test_paper_case_numbers():
    scene = load_scene(INPUTS / "paper_test_case.toml")
    mat = derive_materials(scene)["aluminium"]
    assert mat.m == pytest.approx(0.0216, rel=1e-12)
    assert mat.l0 == 0.02
    assert mat.k == pytest.approx(3.375e8, rel=1e-12)
    assert mat.tau == pytest.approx(1.6e-4, rel=1e-12)
    assert mat.r0 == pytest.approx(0.45 * 0.02, rel=1e-12)
    assert mat.lbar == pytest.approx(1.016 * 0.02, rel=1e-12)
    assert (mat.eta, mat.f) == (0.2, 1.0)
    _, _, snap, num, derived = plan(scene)
    b = derived.bodies
    assert b["projectile"].mass == pytest.approx(0.5832, rel=1e-12)
    assert b["target"].mass == pytest.approx(10.8, rel=1e-12)
    assert (b["projectile"].count, b["target"].count) == (27, 500)
    assert derived.impact.projectile_ke_per_target_mass == pytest.approx(2.7e5, rel=0.02)
    # the reference case runs its full 2e-3 s
    assert num.nsteps * num.dt == pytest.approx(2e-3, rel=1e-12)
    assert scene.numerics.duration == 2e-3


def test_paper_scene_is_exactly_section3():
    with open(INPUTS / "paper_test_case.toml", "rb") as fh:
        d = tomllib.load(fh)
    assert d["impact"]["speed"] == 3162.0
    assert d["impact"]["azimuth_deg"] == 18.0
    assert d["bodies"]["projectile"]["elements"] == [3, 3, 3]
    assert d["bodies"]["target"]["elements"] == [5, 10, 10]
    assert d["bodies"]["target"].get("flaws", 0) == 0
