"""Claims of the scene format that had no test: two materials, placement =
'given', a non-zero impact parameter; each checked against numbers derived
by hand."""
import math

import numpy as np
import pytest

import scenes
from workflow.rundir import plan

BASE = scenes.load()
CU = dict(table="Cu", density=8960.0, vs=3900.0, l0=0.02, r0_over_l0=0.45,
          lbar_over_l0=1.02, tau_over_l0_vs=20.0, eta=0.4)


def two_materials():
    d = scenes.edited(BASE, **{"materials.copper": CU, "bodies.projectile.material": "copper"})
    return d


def test_two_materials_get_their_own_masses_springs_and_mixed_contacts():
    p = plan(two_materials())
    al, cu = p.materials["aluminium"], p.materials["copper"]
    assert cu.m == pytest.approx(8960.0 * 0.02 ** 3)
    assert cu.k == pytest.approx(cu.m * (3900.0 / 0.02) ** 2)
    body = {b.name: b for b in p.placed}
    snap = p.snapshot
    assert np.allclose(snap.masses[snap.types == body["projectile"].index], cu.m)
    assert np.allclose(snap.masses[snap.types == body["target"].index], al.m)
    # contact of unlike materials: d = r0_i + r0_j, eta the mean (docs/decisions.md 5.2.8)
    i, j = sorted((body["target"].index, body["projectile"].index))
    pair = p.numerics.pair[(i, j)]
    assert pair["d"] == pytest.approx(al.r0 + cu.r0)
    assert pair["eta"] == pytest.approx(0.5 * (0.2 + 0.4))
    text = p.files["system.data"]
    bond = {int(ln.split()[0]): [float(x) for x in ln.split()[1:]]
            for ln in text.split("\nBond Coeffs")[1].split("\n\n")[1].splitlines()}
    assert bond[body["projectile"].index] == pytest.approx([cu.k, cu.l0, cu.lbar, cu.tau, 1.0])
    assert bond[body["target"].index] == pytest.approx([al.k, al.l0, al.lbar, al.tau, 1.0])
    # the time step is limited by the stiffer spring
    t_cu = 2 * math.pi * math.sqrt(0.5 * cu.m / cu.k)
    t_al = 2 * math.pi * math.sqrt(0.5 * al.m / al.k)
    assert p.numerics.t_spring_min == pytest.approx(min(t_cu, t_al))


def test_placement_given_keeps_the_centres_and_aims_by_direction():
    d = scenes.edited(BASE, **{"impact.placement": "given", "impact.azimuth_deg": 0.0,
                               "bodies.projectile.center": [-0.3, 0.01, 0.0],
                               "bodies.target.center": [0.0, 0.0, 0.0]})
    d["impact"].pop("gap", None)
    p = plan(d)
    body = {b.name: b for b in p.placed}
    assert np.allclose(body["projectile"].center, [-0.3, 0.01, 0.0])
    assert np.allclose(body["projectile"].velocity - body["target"].velocity, [3162.0, 0, 0])
    # in the centre-of-mass frame the separation of the two centres is kept
    snap = p.snapshot
    com = [snap.positions[snap.types == body[n].index].mean(axis=0) for n in ("projectile", "target")]
    assert np.allclose(com[1] - com[0], [0.3, -0.01, 0.0], atol=1e-12)


def test_placement_given_moving_away_is_refused():
    d = scenes.edited(BASE, **{"impact.placement": "given", "impact.azimuth_deg": 180.0,
                               "bodies.projectile.center": [-0.3, 0.0, 0.0]})
    d["impact"].pop("gap", None)
    with pytest.raises(Exception, match="moves away from the target"):
        plan(d)


@pytest.mark.parametrize("b", [0.0, 0.02, 0.05])
def test_impact_parameter_offsets_the_line_of_flight(b):
    d = scenes.edited(BASE, **{"impact.impact_parameter": b, "impact.azimuth_deg": 0.0,
                               "bodies.target.elements": [5, 7, 7]})
    p = plan(d)
    body = {x.name: x for x in p.placed}
    proj, targ = body["projectile"], body["target"]
    # flight along +x; the perpendicular is z x d = +y: the line passes b from the target centre
    offset = proj.center - targ.center
    assert offset[1] == pytest.approx(b, abs=1e-12)
    assert offset[2] == pytest.approx(0.0, abs=1e-12)
    # and starts gap l0 upstream of the nearest target element
    gap = np.min(np.linalg.norm(proj.positions[:, None] - targ.positions[None], axis=2))
    assert gap == pytest.approx(0.02, rel=1e-6)
