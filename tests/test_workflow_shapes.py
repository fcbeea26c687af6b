"""Bodies of any shape: lattices filling shapes, cavities, layers and their
interface bonds, fcc, masks, Weibull strengths, the impact geometry and
the material table; each against numbers derived by hand."""
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from workflow.errors import SceneError
from workflow.lattice import COORDINATION, fill, site_volume
from workflow.materials import interface_bond, weibull_breakup_strains
from workflow.rundir import plan
from workflow.scene import scene_toml
from workflow.shapes import Shape

REPO = Path(__file__).resolve().parent.parent
L0 = 0.02
AL = dict(table="Al", density=2700.0, vs=2500.0, l0=L0, r0_over_l0=0.45, lbar_over_l0=1.016,
          tau_over_l0_vs=20.0, eta=0.2)
FE = dict(table="iron", l0=L0, r0_over_l0=0.45, lbar_over_l0=1.02, tau_over_l0_vs=10.0, eta=0.4)


def scene(target, projectile=None, impact=None, materials=None, **extra):
    d = dict(title="shapes", materials=materials or dict(al=AL),
             bodies=dict(target=dict(material="al", **target)),
             numerics=dict(duration=1e-5, seed=3), **extra)
    if projectile is not None:
        d["bodies"]["projectile"] = dict(material="al", **projectile)
        d["impact"] = dict(projectile="projectile", target="target", speed=1000.0, **(impact or {}))
    return d


def sites(shape, lattice="sc", l0=L0):
    return fill(lattice, l0, shape.half_extent(), shape.contains)[0]


def lattice_points(radius_sq, lattice="sc"):
    """Sites g (integers; fcc: even sum) with |g|^2 <= radius_sq, counted
    by brute force."""
    r = int(math.isqrt(radius_sq)) + 1
    g = np.mgrid[-r:r + 1, -r:r + 1, -r:r + 1].reshape(3, -1).T
    ok = (g ** 2).sum(axis=1) <= radius_sq
    if lattice == "fcc":
        ok &= g.sum(axis=1) % 2 == 0
    return int(ok.sum())


# ---------------------------------------------------------------- shapes
def test_small_spheres_by_hand():
    # a site at the centre; radius l0 holds the 6 neighbours, sqrt(2) l0 the 12 next
    assert len(sites(Shape("sphere", radius=L0))) == 7
    assert len(sites(Shape("sphere", radius=math.sqrt(2) * L0))) == 19
    # fcc: the 12 nearest neighbours lie at l0
    assert len(sites(Shape("sphere", radius=L0), "fcc")) == 13
    assert len(sites(Shape("sphere", radius=3.3 * L0))) == lattice_points(10)


@pytest.mark.parametrize("lattice", ["sc", "fcc"])
@pytest.mark.parametrize("shape", [
    Shape("sphere", radius=1.0), Shape("ellipsoid", semi_axes=(1.0, 0.7, 0.45)),
    Shape("cylinder", radius=0.6, height=1.5), Shape("block", size=(1.3, 0.9, 0.55))])
def test_volume_converges_to_the_analytic_one(shape, lattice):
    """count x site volume against the shape's volume: the discretisation
    error, averaged over five sizes (it depends on how the surface falls
    between sites), shrinks as the lattice is refined (the table:
    docs/decisions.md 5.2.25)."""
    errors = []
    for n in (6, 24):            # lattice spacings per unit length
        l0 = 1.0 / n
        per_size = []
        for s in (1.0, 1.07, 1.13, 1.21, 1.29):
            scaled = Shape(shape.kind, **{k: (tuple(s * x for x in v) if isinstance(v, tuple) else s * v)
                                          for k in ("size", "radius", "height", "semi_axes")
                                          if (v := getattr(shape, k)) is not None})
            count = len(sites(scaled, lattice, l0))
            per_size.append(abs(count * site_volume(lattice, l0) / scaled.volume() - 1))
        errors.append(np.mean(per_size))
    assert errors[1] < 0.5 * errors[0] and errors[1] < 0.04


def test_cavities_hold_no_element_and_remove_exactly_their_sites():
    cav = dict(shape="sphere", radius=math.sqrt(2) * L0)
    p = plan(scene(dict(shape="sphere", radius=3.3 * L0, cavities=[cav])))
    body = p.placed[0]
    assert len(body.local) == lattice_points(10) - 19
    q = body.to_body_frame(body.positions)
    assert np.linalg.norm(q, axis=1).min() > math.sqrt(2) * L0 * (1 + 1e-6)
    # off-centre and rotated: no element inside
    cav = dict(shape="ellipsoid", semi_axes=[0.03, 0.015, 0.015], center=[0.02, 0.0, 0.01],
               orientation=[0.0, 0.0, 30.0])
    body = plan(scene(dict(shape="sphere", radius=0.1, cavities=[cav]))).placed[0]
    inside = Shape("ellipsoid", semi_axes=(0.03, 0.015, 0.015))
    from workflow.assemble import _in_region
    spec = Shape("ellipsoid", semi_axes=(0.03, 0.015, 0.015), center=(0.02, 0.0, 0.01),
                 orientation=(0.0, 0.0, 30.0))
    assert not inside.contains(_in_region(spec, body.to_body_frame(body.positions))).any()
    full = plan(scene(dict(shape="sphere", radius=0.1))).placed[0]
    assert 0 < len(full.local) - len(body.local) < 1.2 * inside.volume() / L0 ** 3 + 10


def test_a_body_centred_on_its_centre_of_mass():
    # a cavity off-centre moves the centre of mass towards the other side
    cav = dict(shape="sphere", radius=0.04, center=[0.05, 0.0, 0.0])
    p = plan(scene(dict(shape="sphere", radius=0.1, cavities=[cav], center=[1.0, 2.0, 3.0])))
    body = p.placed[0]
    assert np.allclose(body.local.mean(axis=0), 0.0, atol=1e-15)
    assert body.body_com[0] < 0 and np.allclose(body.body_com[1:], 0, atol=1e-12)
    assert np.allclose(body.geometric_center, [1.0 - body.body_com[0], 2.0, 3.0])


# ---------------------------------------------------------------- layers
def test_core_mantle_types_and_interface_bonds():
    """A 4 x 1 x 1 rod, the upper half iron: 3 bonds, one aluminium, one
    across the interface, one iron; the interface rule by hand."""
    layer = dict(material="fe", shape="block", size=[2 * L0, L0, L0], center=[L0, 0.0, 0.0])
    p = plan(scene(dict(elements=[4, 1, 1], layers=[layer]), materials=dict(al=AL, fe=FE)))
    body, snap = p.placed[0], p.snapshot
    al, fe = p.materials["al"], p.materials["fe"]
    assert [t.material.name for t in body.parts] == ["al", "fe"]
    assert snap.types.tolist() == [1, 1, 2, 2]
    assert np.allclose(snap.masses, [al.m, al.m, fe.m, fe.m])
    kinds = {t.index: t for t in body.bond_table}
    assert sorted(snap.bond_types.tolist()) == [1, 2, 3] and kinds[3].kind == "interface"
    k, l0, lbar, tau, f = kinds[3].coeffs
    assert k == pytest.approx(2 * al.k * fe.k / (al.k + fe.k))
    ea, ef = 0.016, 0.02
    assert lbar / l0 - 1 == pytest.approx(min(ea * (al.k + fe.k) / (2 * fe.k), ef * (al.k + fe.k) / (2 * al.k)))
    assert 1 / tau == pytest.approx(0.5 * (1 / al.tau + 1 / fe.tau))
    # the interface bond in the data file; its spring period limits the step too
    coeffs = p.files["system.data"].split("\nBond Coeffs")[1].split("\n\n")[1].splitlines()
    assert [float(x) for x in coeffs[2].split()[1:]] == pytest.approx([k, l0, lbar, tau, f])
    assert p.derived.document["bond_types"]["3"]["materials"] == ["al", "fe"]
    assert p.numerics.pair[(1, 2)]["eta"] == pytest.approx(0.3)


def test_interface_override_and_rule_for_like_materials():
    layer = dict(material="fe", shape="block", size=[2 * L0, L0, L0], center=[L0, 0.0, 0.0])
    p = plan(scene(dict(elements=[4, 1, 1], layers=[layer]), materials=dict(al=AL, fe=FE),
                   interfaces=[dict(materials=["fe", "al"], lbar_over_l0=1.001, k=1.0e8)]))
    t = p.placed[0].bond_table[2]
    assert t.coeffs[0] == 1.0e8 and t.coeffs[2] == pytest.approx(1.001 * L0)
    assert "overridden" in t.rule
    al = p.materials["al"]
    same = interface_bond(al, al)
    assert (same["k"], same["lbar"], same["tau"], same["f"]) == pytest.approx((al.k, al.lbar, al.tau, al.f))


def test_layers_must_share_the_lattice_spacing():
    layer = dict(material="fe", shape="sphere", radius=0.02)
    with pytest.raises(SceneError, match=r"bodies\.target\.layers\[0\]\.material = 'fe': has l0 = 0\.01 m"):
        plan(scene(dict(shape="sphere", radius=0.05, layers=[layer]),
                   materials=dict(al=AL, fe=dict(FE, l0=0.01))))


# ---------------------------------------------------------------- fcc
def test_fcc_block_bonds_coordination_and_count():
    p = plan(scene(dict(elements=[3, 3, 3], lattice="fcc")))
    snap = p.snapshot
    assert snap.N == 4 * 27
    assert np.allclose(snap.bond_lengths(), L0, rtol=1e-12)
    # 6 offset directions, each with n (2n - 1)^2 pairs in a block of n cells
    assert len(snap.bonds) == 6 * 3 * 5 ** 2
    deg = np.bincount(snap.bonds.ravel(), minlength=snap.N)
    assert deg.max() == COORDINATION["fcc"] == 12
    # every pair at l0 is bonded, none closer
    tree = cKDTree(snap.positions)
    assert len(tree.query_pairs(L0 * 1.001)) == len(snap.bonds)
    assert not tree.query_pairs(L0 * 0.999)
    # the mass of one site's volume
    assert p.materials["al"].m == pytest.approx(2700.0 * L0 ** 3 / math.sqrt(2))
    assert snap.total_mass() == pytest.approx(2700.0 * (3 * math.sqrt(2) * L0) ** 3)


@pytest.mark.parametrize("lattice", ["sc", "fcc"])
def test_derived_spring_constant_gives_the_sound_speed(lattice):
    """Long waves along a cube axis from the generated bonds of an interior
    site: omega(q)^2 = the largest eigenvalue of (k/m) sum (1 - cos q.R)
    Rhat Rhat^T, and omega/q = vs."""
    p = plan(scene(dict(shape="sphere", radius=3 * L0, lattice=lattice)))
    mat, snap = p.materials["al"], p.snapshot
    centre = int(np.argmin(np.linalg.norm(snap.positions - snap.positions.mean(axis=0), axis=1)))
    b = snap.bonds[(snap.bonds == centre).any(axis=1)]
    other = np.where(b[:, 0] == centre, b[:, 1], b[:, 0])
    R = snap.positions[other] - snap.positions[centre]
    assert len(R) == COORDINATION[lattice]
    q = 1e-3 / L0
    for axis in np.eye(3):
        w = 1 - np.cos(q * R @ axis)
        Rhat = R / np.linalg.norm(R, axis=1)[:, None]
        D = mat.k / mat.m * np.einsum("n,ni,nj->ij", w, Rhat, Rhat)
        assert math.sqrt(np.linalg.eigvalsh(D).max()) / q == pytest.approx(2500.0, rel=1e-6)


def test_fcc_from_youngs_modulus_and_its_spring_limit():
    mat = dict(AL, E=70e9)
    mat.pop("vs")
    p = plan(scene(dict(elements=[2, 2, 2], lattice="fcc"), materials=dict(al=mat)))
    m = p.materials["al"]
    a = math.sqrt(2) * L0
    assert m.k == pytest.approx(0.75 * a * 70e9)           # E[100] = 4k/(3a)
    assert m.vs == pytest.approx(math.sqrt(1.5 * 70e9 / 2700.0))    # sqrt(C11/rho)
    # the fastest fcc mode is 2 omega_pair: the spring period is shortened by sqrt(2)
    assert p.numerics.t_spring_min == pytest.approx(2 * math.pi * math.sqrt(0.5 * m.m / m.k) / math.sqrt(2))


def test_a_material_on_two_lattices_is_refused():
    with pytest.raises(SceneError, match=r"bodies\.projectile\.lattice = 'fcc': materials\.al is also used"):
        plan(scene(dict(elements=[3, 3, 3]), projectile=dict(elements=[1, 1, 1], lattice="fcc")))


# ---------------------------------------------------------------- masks
def _mask_scene(tmp_path, mask_value, write=None):
    if write is not None:
        np.save(tmp_path / "m.npy", write, allow_pickle=True)
    path = tmp_path / "s.toml"
    path.write_text(scene_toml(scene(dict(shape="mask", mask=mask_value, voxel=L0))))
    return path


def test_mask_of_a_cube_and_of_a_sphere(tmp_path):
    cube = np.zeros((6, 6, 6), bool)
    cube[1:5, 1:5, 1:5] = True
    p = plan(_mask_scene(tmp_path, "m.npy", cube))
    # voxels centred on the body: sites at -2..1 l0 (a site on a face belongs to the upper voxel)
    assert p.snapshot.N == 64 and len(p.snapshot.bonds) == 3 * 3 * 16
    assert p.derived.document["bodies"]["target"]["shape"]["mask"]["true_voxels"] == 64
    g = np.indices((20, 20, 20)) - 9.5
    ball = (g ** 2).sum(axis=0) <= 8.0 ** 2
    n_mask = plan(_mask_scene(tmp_path, "m.npy", ball)).snapshot.N
    n_sphere = plan(scene(dict(shape="sphere", radius=8 * L0))).snapshot.N
    assert abs(n_mask / n_sphere - 1) < 0.05


@pytest.mark.parametrize("value,content,message", [
    ("../m.npy", None, "must stay inside the scene file's directory"),
    ("/etc/passwd.npy", None, "must be a path relative to the scene file's directory"),
    ("m.txt", None, "must be a .npy file"),
    ("missing.npy", None, "cannot be read"),
    ("m.npy", np.array([{"a": 1}], dtype=object).reshape(1, 1, 1), "must hold a boolean array"),
    ("m.npy", np.ones((3, 3, 3), np.uint8), "must hold a boolean array"),
    ("m.npy", np.ones((3, 3), bool), "must hold a 3-D array"),
    ("m.npy", np.zeros((3, 3, 3), bool), "has no true voxel"),
])
def test_bad_masks_are_refused_with_the_key(tmp_path, value, content, message):
    path = _mask_scene(tmp_path, value, content)
    with pytest.raises(SceneError, match=r"bodies\.target\.mask = .*" + message.replace(".", r"\.")):
        plan(path)


def test_mask_symlink_out_of_the_directory_and_truncated_file(tmp_path):
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    np.save(outside / "m.npy", np.ones((2, 2, 2), bool))
    inner = tmp_path / "scene"
    inner.mkdir()
    (inner / "m.npy").symlink_to(outside / "m.npy")
    with pytest.raises(SceneError, match="must stay inside"):
        plan(_mask_scene(inner, "m.npy"))
    (inner / "m.npy").unlink()
    np.save(inner / "m.npy", np.ones((4, 4, 4), bool))
    data = (inner / "m.npy").read_bytes()
    (inner / "m.npy").write_bytes(data[:-5])
    with pytest.raises(SceneError, match="does not match its header"):
        plan(_mask_scene(inner, "m.npy"))
    with pytest.raises(SceneError, match="a mask needs a scene file"):
        plan(scene(dict(shape="mask", mask="m.npy", voxel=L0)))


def test_mask_too_large_for_the_limits(tmp_path):
    from workflow.limits import Limits
    np.save(tmp_path / "m.npy", np.ones((10, 10, 10), bool))
    with pytest.raises(SceneError, match="1,000 voxels; at most 640"):
        plan(_mask_scene(tmp_path, "m.npy"), limits=Limits(max_elements=10))


# ---------------------------------------------------------------- Weibull
def test_weibull_strengths_follow_the_asked_distribution():
    m_w, scale, types = 6.0, 0.02, 40
    mat = dict(AL, weibull_modulus=m_w, weibull_scale=scale, weibull_types=types)
    p = plan(scene(dict(elements=[20, 20, 20]), materials=dict(al=mat)))
    table = {t.index: t for t in p.placed[0].bond_table}
    assert len(table) == types and all(t.kind == "weibull" for t in table.values())
    strain = np.array([table[t].coeffs[2] / L0 - 1 for t in p.snapshot.bond_types])
    n = len(strain)
    x = np.sort(strain)
    cdf = 1 - np.exp(-(x / scale) ** m_w)
    ks = max(np.abs(cdf - np.arange(1, n + 1) / n).max(), np.abs(cdf - np.arange(n) / n).max())
    # quantile types: within half a type's probability, plus the sampling (KS 99.9 %: 1.95/sqrt(n))
    assert ks < 0.5 / types + 1.95 / math.sqrt(n)
    assert np.median(strain) == pytest.approx(scale * math.log(2) ** (1 / m_w), rel=0.02)
    # every type equally likely; seeded
    counts = np.bincount(p.snapshot.bond_types, minlength=types + 1)[1:]
    assert counts.min() > 0.8 * n / types
    again = plan(scene(dict(elements=[20, 20, 20]), materials=dict(al=mat)))
    assert np.array_equal(again.snapshot.bond_types, p.snapshot.bond_types)
    assert weibull_breakup_strains(scale, m_w, types)[0] == pytest.approx(
        scale * (-math.log(1 - 0.5 / types)) ** (1 / m_w))


# ---------------------------------------------------------------- impact geometry
def _line_offset(p):
    """Offset of the projectile's line of flight from the target's COM and
    its direction."""
    body = {b.name: b for b in p.placed}
    d = np.array(body["projectile"].info["direction"])
    r = body["projectile"].center - body["target"].center
    return r - np.dot(r, d) * d, d, body


def test_impact_direction_in_3d_and_a_2d_offset():
    imp = dict(direction=[1.0, 1.0, 1.0], offset=[0.02, -0.03])
    p = plan(scene(dict(shape="sphere", radius=0.1), projectile=dict(elements=[2, 2, 2]), impact=imp))
    off, d, body = _line_offset(p)
    assert np.allclose(d, np.ones(3) / math.sqrt(3))
    e1 = np.cross([0, 0, 1.0], d)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    assert np.allclose(off, 0.02 * e1 - 0.03 * e2, atol=1e-12)
    assert e2[2] > 0          # e2 points upwards
    v = body["projectile"].velocity - body["target"].velocity
    assert np.allclose(v, 1000.0 * d)
    # a vertical flight: e1 = +x
    p = plan(scene(dict(shape="sphere", radius=0.1), projectile=dict(elements=[2, 2, 2]),
                   impact=dict(direction=[0.0, 0.0, -1.0], offset=[0.03, 0.0])))
    off, d, _ = _line_offset(p)
    assert np.allclose(off, [0.03, 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("angle", [0.0, 30.0, 60.0])
def test_impact_angle_on_a_sphere(angle):
    imp = dict(azimuth_deg=0.0, elevation_deg=20.0, impact_angle_deg=angle, offset_angle_deg=90.0)
    cav = dict(shape="sphere", radius=0.03, center=[0.0, 0.05, 0.0])   # COM off the centre
    p = plan(scene(dict(shape="sphere", radius=0.1, cavities=[cav]), projectile=dict(elements=[2, 2, 2]),
                   impact=imp))
    body = {b.name: b for b in p.placed}
    d = np.array(body["projectile"].info["direction"])
    r = body["projectile"].center - body["target"].geometric_center
    off = r - np.dot(r, d) * d
    assert np.linalg.norm(off) == pytest.approx(0.1 * math.sin(math.radians(angle)), abs=1e-12)
    if angle:
        e1 = np.cross([0, 0, 1.0], d)
        e1 /= np.linalg.norm(e1)
        assert np.allclose(off / np.linalg.norm(off), np.cross(d, e1))     # offset_angle 90: along e2
    assert body["projectile"].info["impact_angle_deg"] == pytest.approx(angle, abs=1e-9)


def test_impact_parameter_keeps_its_old_meaning():
    imp = dict(azimuth_deg=0.0, impact_parameter=0.03)
    p = plan(scene(dict(elements=[5, 7, 7]), projectile=dict(elements=[3, 3, 3]), impact=imp))
    off, _, _ = _line_offset(p)
    assert np.allclose(off, [0.0, 0.03, 0.0], atol=1e-12)


@pytest.mark.parametrize("target,impact,message", [
    (dict(elements=[3, 3, 3]), dict(impact_angle_deg=30.0),
     r"impact\.impact_angle_deg = 30\.0: needs a target of shape = 'sphere'"),
    (dict(shape="sphere", radius=0.1), dict(impact_angle_deg=90.0),
     r"impact\.impact_angle_deg = 90\.0: must be in \[0, 90\)"),
    (dict(shape="sphere", radius=0.1), dict(offset=[0.01, 0.0], impact_parameter=0.01),
     r"impact\.offset: give one of"),
    (dict(shape="sphere", radius=0.1), dict(direction=[1.0, 0.0, 0.0], azimuth_deg=10.0),
     r"impact\.azimuth_deg: give the direction"),
    (dict(shape="sphere", radius=0.1), dict(direction=[0.0, 0.0, 0.0]),
     r"impact\.direction = \[0\.0, 0\.0, 0\.0\]: must be a non-zero vector"),
    (dict(shape="sphere", radius=0.1), dict(offset=[0.5, 0.0]), r"impact\.offset = \[0\.5, 0\.0\]: too large"),
    (dict(shape="sphere", elements=[3, 3, 3], radius=0.1), {}, r"bodies\.target\.elements: not a key of shape"),
    (dict(shape="cylinder", radius=0.1), {}, r"bodies\.target: shape = 'cylinder' needs height"),
    (dict(shape="torus", radius=0.1), {}, r"bodies\.target\.shape = 'torus': must be one of"),
    (dict(shape="sphere", radius=0.1, cavities=[dict(shape="sphere", radius=0.2)]), {},
     r"bodies\.target: holds no element"),
    (dict(shape="sphere", radius=0.1, layers=[dict(material="al", shape="sphere", radius=0.001,
                                                   center=[0.005, 0.005, 0.005])]), {},
     r"bodies\.target\.layers\[0\]: holds no element"),
    (dict(shape="sphere", radius=0.1, cavities=[dict(radius=0.01)]), {},
     r"bodies\.target\.cavities\[0\]\.shape: missing required key"),
])
def test_bad_geometry_is_one_line_naming_the_key(target, impact, message):
    with pytest.raises(SceneError, match=message):
        plan(scene(target, projectile=dict(elements=[2, 2, 2]), impact=impact))


def test_bodies_overlapping_a_sphere_are_refused():
    d = scene(dict(shape="sphere", radius=0.1), projectile=dict(elements=[2, 2, 2], center=[-0.05, 0.0, 0.0]),
              impact=dict(placement="given"))
    with pytest.raises(SceneError, match="overlap at start"):
        plan(d)
    # in the hollow of a sphere the projectile touches nothing
    d["bodies"]["target"]["cavities"] = [dict(shape="sphere", radius=0.08)]
    d["bodies"]["projectile"]["center"] = [-0.02, 0.0, 0.0]
    assert plan(d).snapshot.N > 8


# ---------------------------------------------------------------- materials
def test_table_entries_have_sources_and_edge_warnings():
    from workflow.materials import CHECKED, TABLE
    for name in ("iron", "basalt", "ice", "glass_pyrex"):
        row = TABLE[name]
        given = [k for k in ("density", "vs", "E", "eps", "lam", "Tf") if row.get(k) is not None]
        assert given and all(k in row["sources"] for k in given), name
        assert set(CHECKED[name]) == set(row["sources"]), name   # docs/bodies.md lists each
    glass = dict(table="glass_pyrex", l0=L0, tau_over_l0_vs=20.0, eta=0.2)
    p = plan(scene(dict(elements=[3, 3, 3]), materials=dict(al=glass)))
    warning = p.numerics.warnings[0]
    assert warning.startswith("materials.al.r0_over_l0 (eq. 6): r0/l0 = 0.499928 is within 1% of 0.5")
    assert "WARNING: materials.al.r0_over_l0" in p.files["derivation.txt"]
    assert not plan(scene(dict(elements=[3, 3, 3]))).numerics.warnings
    ice = dict(table="ice", l0=L0, r0_over_l0=0.45, tau_over_l0_vs=20.0, eta=0.2)
    with pytest.raises(SceneError, match=r"materials\.al\.lbar_over_l0 \(eq\. 7\) = 1\.0: must be > 1"):
        plan(scene(dict(elements=[3, 3, 3]), materials=dict(al=ice)))
    weak = dict(AL, f=0.99)
    assert "chain reaction" in plan(scene(dict(elements=[3, 3, 3]), materials=dict(al=weak))).numerics.warnings[0]


def _numbers_by_column(text):
    """The data file as ``(section, row tokens)``: the section is the last
    line that starts with a word (Masses, Atoms, ...)."""
    section, rows = "header", []
    for line in text.splitlines():
        tokens = line.split("#")[0].split()
        if tokens and tokens[0][0].isalpha():
            section = line
        rows.append((section, tokens))
    return rows


def assert_same_data_file(got, want, rel=1e-14):
    """Integers and words exactly, floats to ``rel`` of the largest value
    of their column in ``want`` (a coordinate near 0 is compared at the
    scale of the body, not of itself)."""
    got_rows, want_rows = _numbers_by_column(got), _numbers_by_column(want)
    assert len(got_rows) == len(want_rows)
    scale = {}
    for section, tokens in want_rows:
        for c, tok in enumerate(tokens):
            try:
                value = abs(float(tok))
            except ValueError:
                continue
            scale[section, c] = max(scale.get((section, c), 0.0), value)
    for n, ((section, a), (_, b)) in enumerate(zip(got_rows, want_rows), 1):
        assert len(a) == len(b), (n, a, b)
        for c, (x, y) in enumerate(zip(a, b)):
            try:
                float(y)
                word = y.lstrip("-").isdigit()           # an integer
            except ValueError:
                word = True
            if word:
                assert x == y, (n, section, x, y)
            else:
                assert abs(float(x) - float(y)) <= rel * scale[section, c], (n, section, x, y)


def test_reference_case_generates_the_same_system_data():
    """system.data of the reference case and of the small test against the
    files kept in tests/data (written by workflow/reproducible.py's exact
    arithmetic, commit of issue 19; before it the sums went through BLAS
    and the files differed by CPU in their last bits)."""
    import tomllib
    for name in ("paper_test_case", "small_test"):
        data = tomllib.loads((REPO / "inputs" / f"{name}.toml").read_text())
        data["numerics"]["contact_method"] = "spring"
        want = (REPO / "tests" / "data" / f"{name}.system.data").read_text()
        assert_same_data_file(plan(data).files["system.data"], want)


def test_the_golden_comparison_sees_a_changed_element():
    text = (REPO / "tests" / "data" / "small_test.system.data").read_text()
    assert_same_data_file(text.replace("-0.050000000000000003", "-0.050000000000000017", 1), text)
    with pytest.raises(AssertionError):
        assert_same_data_file(text.replace("-0.050000000000000003", "-0.05000000000001", 1), text)
    with pytest.raises(AssertionError):
        assert_same_data_file(text.replace("\n1 1 1 ", "\n1 2 1 ", 1), text)


@pytest.mark.slow
def test_a_million_element_sphere_generates():
    """Its generation time is measured by `make bench-bodies` (benchmarks/bodies.py)
    (docs/bodies.md), not here."""
    from workflow.assemble import _fill_body
    from workflow.derive import derive_materials
    from workflow.scene import parse_scene
    s = parse_scene(scene(dict(shape="sphere", radius=62 * L0, lattice="fcc")))
    pos, bonds, *_ = _fill_body("target", s.bodies["target"], derive_materials(s)["al"])
    assert len(pos) > 1_000_000 and len(bonds) > 5.5 * len(pos)


@pytest.mark.parametrize("name", ["sphere_offcentre", "core_mantle", "mask_body", "fcc_target"])
def test_example_scenes_generate(name):
    p = plan(REPO / "inputs" / f"{name}.toml")
    assert p.snapshot.N > 100 and not [w for w in p.numerics.warnings if "r0/l0" in w]
    body = {b.name: b for b in p.placed}
    if name == "sphere_offcentre":
        assert body["projectile"].info["impact_angle_deg"] == pytest.approx(45.0, abs=1e-9)
    if name == "core_mantle":
        assert [t.material.name for t in body["target"].parts] == ["basalt", "iron"]
        assert body["target"].bond_table[-1].coeffs[2] == pytest.approx(1.003 * 0.02)
    if name == "mask_body":
        assert p.derived.document["bodies"]["rock"]["shape"]["mask"]["true_voxels"] == 2194
    if name == "fcc_target":
        assert body["target"].lattice == "fcc" and len(body["target"].bond_table) == 32
