"""The catalog's shapes, spins, compositions and distributions on
hand-built fragments, the summary entries, the labelled last snapshot, and
one small impact of a layered sphere through LAMMPS."""
import json
import math

import numpy as np
import pandas as pd
import pytest

import commands
from analysis import run_analysis
from analysis.composition import element_info
from rundir.records import Derived
from analysis.fragments import (FragmentAnalysis, mass_above_speed, shape_medians, size_distribution,
                                weighted_median)
from analysis.pipeline import impact_summary
from analysis.testing import write_tiny_run

L0 = 0.02


def grid(nx, ny, nz):
    """Sites of an nx x ny x nz block (spacing L0) and its bonds (as ids 1..N)."""
    g = np.indices((nx, ny, nz)).reshape(3, -1).T.astype(float)
    x = g * L0
    ids = np.arange(1, len(x) + 1)
    index = np.arange(len(x)).reshape(nx, ny, nz)
    pairs = [np.stack([index[:-1].ravel(), index[1:].ravel()], 1),
             np.stack([index[:, :-1].ravel(), index[:, 1:].ravel()], 1),
             np.stack([index[:, :, :-1].ravel(), index[:, :, 1:].ravel()], 1)]
    return x, ids, np.concatenate(pairs) + 1


def rigid(x, omega, velocity):
    c = x.mean(axis=0)
    return velocity + np.cross(omega, x - c)


def test_rotating_rod_axes_and_spin():
    x, ids, bonds = grid(6, 1, 1)
    x = x @ np.array([[0.6, 0.8, 0], [-0.8, 0.6, 0], [0, 0, 1.0]]) + [1.0, -2.0, 0.5]   # rotated, moved
    omega = np.array([0, 0, 12.0])
    v = rigid(x, omega, [5.0, 0, 0])
    m = np.full(6, 0.2)
    cat = FragmentAnalysis(ids, m, x, v, bonds, volumes=np.full(6, L0 ** 3)).run().results.catalog
    row = cat.iloc[0]
    # the box of the same second moments: a rod of n cubes of edge l0
    assert (row.a_m, row.b_m, row.c_m) == pytest.approx((6 * L0, L0, L0), rel=1e-9)
    assert [row.spin_x_rad_s, row.spin_y_rad_s, row.spin_z_rad_s] == pytest.approx([0, 0, 12.0], abs=1e-9)
    assert row.spin_period_s == pytest.approx(2 * math.pi / 12.0)
    assert row.diameter_m == pytest.approx((6 * 6 * L0 ** 3 / math.pi) ** (1 / 3))
    # spin about the rod's own axis is not seen by point masses: only the perpendicular part
    axis = x[-1] - x[0]
    axis /= np.linalg.norm(axis)
    v = rigid(x, 3.0 * axis + np.array([0, 0, 2.0]), np.zeros(3))
    row = FragmentAnalysis(ids, m, x, v, bonds).run().results.catalog.iloc[0]
    assert [row.spin_x_rad_s, row.spin_y_rad_s, row.spin_z_rad_s] == pytest.approx([0, 0, 2.0], abs=1e-9)
    assert math.isnan(row.diameter_m)        # no volumes: points
    assert row.a_m == pytest.approx(L0 * math.sqrt(35))    # sqrt(12 (n^2 - 1) l0^2 / 12)


def test_spinning_plate_axes_and_spin():
    x, ids, bonds = grid(5, 3, 1)
    omega = np.array([1.0, -2.0, 4.0])
    v = rigid(x, omega, [0.0, 1.0, 0.0])
    n = len(x)
    cat = FragmentAnalysis(ids, np.full(n, 0.3), x, v, bonds, volumes=np.full(n, L0 ** 3)).run().results.catalog
    row = cat.iloc[0]
    assert (row.a_m, row.b_m, row.c_m) == pytest.approx((5 * L0, 3 * L0, L0), rel=1e-9)
    assert [row.spin_x_rad_s, row.spin_y_rad_s, row.spin_z_rad_s] == pytest.approx(omega, rel=1e-9)
    assert row.vy_m_s == pytest.approx(0.0, abs=1e-12)    # one fragment: at rest in the COM frame
    # a single element: no spin, infinite period, the cube's own extent
    one = FragmentAnalysis([7], [1.0], [[0, 0, 0]], [[1, 2, 3]], np.zeros((0, 2)),
                           volumes=[L0 ** 3]).run().results.catalog.iloc[0]
    assert (one.a_m, one.b_m, one.c_m) == pytest.approx((L0, L0, L0))
    assert math.isinf(one.spin_period_s) and one.spin_z_rad_s == 0


def test_mass_per_material_and_body_sum_to_the_fragment_mass():
    x, ids, bonds = grid(4, 2, 1)
    keep = [(a, b) for a, b in bonds.tolist() if not (a in (3, 4) and b in (5, 6))]   # two fragments
    m = np.array([1.0, 1.0, 1.0, 1.0, 3.0, 3.0, 3.0, 3.0])
    materials = (np.array([0, 0, 1, 1, 1, 1, 0, 0]), ["rock", "iron"])
    bodies = (np.array([1, 1, 0, 0, 0, 0, 0, 0]), ["target", "projectile"])
    cat = FragmentAnalysis(ids, m, x, np.zeros((8, 3)), keep, materials=materials,
                           bodies=bodies).run().results.catalog
    assert list(cat.columns[-4:]) == ["mass_rock_kg", "mass_iron_kg", "mass_from_target_kg",
                                      "mass_from_projectile_kg"]
    np.testing.assert_allclose(cat["mass_rock_kg"] + cat["mass_iron_kg"], cat["mass_kg"])
    np.testing.assert_allclose(cat["mass_from_target_kg"] + cat["mass_from_projectile_kg"], cat["mass_kg"])
    heavy = cat.iloc[int(np.argmax(cat["mass_kg"]))]
    assert (heavy.mass_kg, heavy.mass_rock_kg, heavy.mass_iron_kg) == (12.0, 6.0, 6.0)
    light = cat.iloc[int(np.argmin(cat["mass_kg"]))]
    assert (light.mass_from_projectile_kg, light.mass_from_target_kg) == (2.0, 2.0)


def _catalog(**columns):
    return pd.DataFrame(columns)


def test_distributions_and_summary_entries_by_hand():
    cat = _catalog(n_elements=[20, 12, 3, 1], mass_kg=[10.0, 6.0, 3.0, 1.0],
                   speed_m_s=[1.0, 5.0, 2.0, 9.0], diameter_m=[0.3, 0.2, 0.1, 0.1],
                   a_m=[1.0, 2.0, 1.0, 1.0], b_m=[0.5, 1.0, 1.0, 1.0], c_m=[0.25, 0.2, 1.0, 1.0],
                   mass_from_projectile_kg=[2.5, 0.0, 0.0, 1.0])
    sizes = size_distribution(cat)
    assert sizes["diameter_m"].tolist() == [0.3, 0.2, 0.1] and sizes["n_fragments_ge"].tolist() == [1, 2, 4]
    speeds = mass_above_speed(cat)
    assert speeds["speed_m_s"].tolist() == [1, 2, 5, 9]
    assert speeds["mass_ge_kg"].tolist() == [20, 10, 7, 1]
    assert speeds["mass_fraction_ge"].tolist() == [1.0, 0.5, 0.35, 0.05]
    # half of the 20 kg moves at 1 m/s: the mass-weighted median
    assert weighted_median(cat["speed_m_s"], cat["mass_kg"]) == 1.0
    assert weighted_median([3.0, 1.0, 2.0], [1.0, 1.0, 5.0]) == 2.0
    assert shape_medians(cat) == (pytest.approx(0.5), pytest.approx(0.175))
    assert shape_medians(cat, min_elements=100) == (None, None)
    derived = Derived.from_document(dict(impact=dict(projectile="projectile", target="t", speed=2000.0),
                                         bodies=dict(projectile=dict(mass=0.5), t=dict(mass=100.0))))
    s = impact_summary(cat, derived)
    assert s["Q_J_kg"] == pytest.approx(0.5 * 0.5 * 2000.0 ** 2 / 100.0)
    assert (s["projectile_mass_kg"], s["target_mass_kg"]) == (0.5, 100.0)
    assert s["largest_projectile_fraction"] == pytest.approx(0.25)
    assert s["mass_weighted_median_speed_m_s"] == 1.0
    assert impact_summary(cat, Derived())["Q_J_kg"] is None


def test_element_info_new_and_old_derived_json():
    new = dict(materials=dict(rock=dict(l0=0.02, r0=0.009), iron=dict(l0=0.02, r0=0.008)),
               bodies=dict(t=dict(type=1, material="rock"), p=dict(type=3, material="iron")),
               atom_types={"1": dict(body="t", material="rock", r0=0.009, site_volume=8e-6),
                           "2": dict(body="t", material="iron", r0=0.008, site_volume=8e-6),
                           "3": dict(body="p", material="iron", r0=0.008, site_volume=5e-6)},
               impact=dict(projectile="p", target="t"))
    info = element_info(Derived.from_document(new), [3, 1, 2, 2])
    assert info.r0.tolist() == [0.008, 0.009, 0.008, 0.008]
    assert info.volume.tolist() == [5e-6, 8e-6, 8e-6, 8e-6]
    assert info.materials[1] == ["rock", "iron"] and info.materials[0].tolist() == [1, 0, 1, 1]
    assert info.bodies[1] == ["t", "p"] and info.bodies[0].tolist() == [1, 0, 0, 0]
    assert info.projectile == "p"
    old = dict(materials=dict(al=dict(l0=0.02, r0=0.009)),
               bodies=dict(target=dict(type=1, material="al"), projectile=dict(type=2, material="al")))
    old = Derived.from_document(old)
    info = element_info(old, [2, 1])
    assert info.volume.tolist() == pytest.approx([8e-6, 8e-6]) and info.bodies[0].tolist() == [1, 0]
    assert element_info(Derived.from_document({"m": 1.0}), [1]) is None
    with pytest.raises(KeyError):
        element_info(old, [3])


def test_labels_written_with_the_last_snapshot(tmp_path):
    d = tmp_path / "run"
    write_tiny_run(d)
    run_analysis(d, figures=False)
    cat = pd.read_csv(d / "fragments.csv")
    labels = pd.read_csv(d / "fragment_labels.csv")
    lines = (d / "fragments.dump").read_text().splitlines()
    assert lines[0] == "ITEM: TIMESTEP" and lines[8] == "ITEM: ATOMS id type mol mass x y z vx vy vz fragment"
    dump = np.array([ln.split() for ln in lines[9:]], dtype=float)
    assert dump[:, 0].tolist() == labels["atom_id"].tolist() == sorted(labels["atom_id"])
    assert dump[:, -1].astype(int).tolist() == labels["fragment_id"].tolist()
    # each fragment's mass from the labels is the catalog's
    mass = pd.Series(dump[:, 3]).groupby(dump[:, -1].astype(int)).sum()
    np.testing.assert_allclose(mass.loc[cat["fragment_id"]].to_numpy(), cat["mass_kg"], rtol=1e-9)
    sizes = pd.read_csv(d / "size_distribution.csv")
    assert sizes.empty    # the tiny run's derived.json has no site volumes
    speeds = pd.read_csv(d / "mass_speed.csv")
    assert speeds["mass_fraction_ge"].iloc[0] == pytest.approx(1.0)


LAYERED = """
title = "layered sphere, tiny"
[materials.rock]
table = "basalt"
l0 = 0.02
r0_over_l0 = 0.45
lbar_over_l0 = 1.01
tau_over_l0_vs = 20.0
eta = 0.2
[materials.iron]
table = "iron"
l0 = 0.02
r0_over_l0 = 0.45
lbar_over_l0 = 1.02
tau_over_l0_vs = 20.0
eta = 0.4
[bodies.target]
material = "rock"
shape = "sphere"
radius = 0.06
layers = [{material = "iron", shape = "sphere", radius = 0.03}]
[bodies.projectile]
material = "iron"
shape = "sphere"
radius = 0.015
[impact]
projectile = "projectile"
target = "target"
speed = 3000.0
impact_angle_deg = 20.0
[numerics]
duration = 4e-6
auto_stop = false
[output]
thermo_interval = 2e-7
"""


@pytest.mark.lammps
def test_a_layered_sphere_impact_runs_and_its_catalog_adds_up(tmp_path):
    scene = tmp_path / "layered.toml"
    scene.write_text(LAYERED)
    out = tmp_path / "run"
    proc = commands.workflow("run", scene, "--np", "1", "--out", out, "--no-figures")
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    derived = json.loads((out / "derived.json").read_text())
    cat = pd.read_csv(out / "fragments.csv")
    summary = json.loads((out / "summary.json").read_text())
    for m in ("rock", "iron"):
        count = sum(derived["bodies"][b]["elements_by_material"].get(m, 0) for b in ("target", "projectile"))
        assert cat[f"mass_{m}_kg"].sum() == pytest.approx(count * derived["materials"][m]["m"], rel=1e-9)
    np.testing.assert_allclose(cat["mass_rock_kg"] + cat["mass_iron_kg"], cat["mass_kg"], rtol=1e-12)
    assert cat["mass_from_projectile_kg"].sum() == pytest.approx(summary["projectile_mass_kg"], rel=1e-9)
    assert summary["Q_J_kg"] == pytest.approx(0.5 * summary["projectile_mass_kg"] * 3000.0 ** 2
                                              / summary["target_mass_kg"])
    assert 0 <= summary["largest_projectile_fraction"] <= 1
    assert summary["validation"]["ok"], summary["validation"]
    # three atom types (rock, iron in the target; iron in the projectile), an interface bond type
    kinds = [t["kind"] for t in derived["bond_types"].values()]
    assert len(derived["atom_types"]) == 3 and kinds.count("interface") == 1
