"""Every invalid scene value is refused before anything runs, with a message
naming the key, its value and the allowed range."""
import copy
from pathlib import Path
import tomllib

import pytest

from workflow import SceneError
from workflow.cli import main
from workflow.rundir import generate, plan
from workflow.scene import parse_scene

INPUTS = Path(__file__).resolve().parent.parent / "inputs"
with open(INPUTS / "paper_test_case.toml", "rb") as _fh:
    PAPER = tomllib.load(_fh)

DIRECT = dict(m=0.0216, k=3.375e8, l0=0.02, r0=0.009, lbar=0.02032,
              tau=1.6e-4, eta=0.2, f=1.0)


def check(data):
    return plan(parse_scene(data))


def edited(path, value, base=None):
    """A copy of the paper scene with the dotted ``path`` set (None deletes)."""
    d = copy.deepcopy(base or PAPER)
    *head, last = path.split(".")
    t = d
    for k in head:
        t = t.setdefault(k, {})
    if value is None:
        del t[last]
    else:
        t[last] = value
    return d


def direct_scene(**changes):
    d = copy.deepcopy(PAPER)
    d["materials"]["aluminium"] = {**DIRECT, **changes}
    return d


CASES = [
    # unknown and missing keys
    (edited("materials.aluminium.colour", "red"), r"materials\.aluminium: unknown key\(s\) colour"),
    (edited("numerics.dtt", 1e-7), r"numerics: unknown key\(s\) dtt"),
    (edited("extra", {}), r"unknown key\(s\) extra"),
    (edited("bodies.target.elements", None), r"bodies\.target\.elements: missing required key"),
    (edited("numerics.duration", None), r"numerics\.duration: missing required key"),
    (edited("impact.speed", None), r"impact\.speed: missing required key"),
    (edited("materials.aluminium.vs", None), r"materials\.aluminium\.vs: missing required key"),
    # lattice geometry
    (edited("materials.aluminium.r0_over_l0", 0.5), r"materials\.aluminium\.r0_over_l0 = 0\.5: must be < 0\.5"),
    (direct_scene(r0=0.01), r"materials\.aluminium\.r0 = 0\.01: must be < l0/2 = 0\.01 m"),
    (edited("materials.aluminium.lbar_over_l0", 1.0), r"materials\.aluminium\.lbar_over_l0 = 1\.0: must be > 1"),
    (direct_scene(lbar=0.02), r"materials\.aluminium\.lbar = 0\.02: must be > l0 = 0\.02 m"),
    # contact, weakening, damping, flaws
    (edited("materials.aluminium.eta", 1.2), r"materials\.aluminium\.eta = 1\.2: must be in \[0, 1\]"),
    (edited("materials.aluminium.eta", -0.1), r"materials\.aluminium\.eta = -0\.1: must be in \[0, 1\]"),
    (edited("materials.aluminium.f", 0.0), r"materials\.aluminium\.f = 0\.0: must be in \(0, 1\]"),
    (edited("materials.aluminium.f", 1.5), r"materials\.aluminium\.f = 1\.5: must be in \(0, 1\]"),
    (direct_scene(tau=-1e-4), r"materials\.aluminium\.tau = -0\.0001: must be >= 0"),
    (edited("materials.aluminium.tau_over_l0_vs", -1.0), r"tau_over_l0_vs = -1\.0: must be >= 0"),
    (edited("bodies.target.flaws", 1.0), r"bodies\.target\.flaws = 1\.0: must be in \[0, 1\)"),
    (edited("bodies.target.flaws", -0.1), r"bodies\.target\.flaws = -0\.1: must be in \[0, 1\)"),
    # sizes
    (edited("bodies.target.elements", [5, 0, 10]), r"bodies\.target\.elements\[1\] = 0: must be an integer >= 1"),
    (edited("bodies.target.elements", [5, 10]), r"bodies\.target\.elements = \[5, 10\]: must be a list of 3"),
    (edited("materials.aluminium.l0", -0.02), r"materials\.aluminium\.l0 = -0\.02: must be in \[1e-12, 10000\]"),
    (edited("materials.aluminium.density", 0), r"materials\.aluminium\.density = 0\.0: must be in \(0, 100000\]"),
    (edited("bodies.target.size", [0.1, 0.2, 0.3]), r"bodies\.target\.size\[2\] = 0\.3: eq\. \(4\) needs size/elements = l0 = 0\.02 m"),
    (edited("numerics.duration", 0.0), r"numerics\.duration = 0\.0: must be > 0"),
    (edited("impact.speed", -3162.0), r"impact\.speed = -3162\.0: must be in \(0, 1e\+06\]"),
    # names and types
    (edited("bodies.target.material", "steel"), r"bodies\.target\.material = 'steel': must name"),
    (edited("materials.aluminium.table", "Unobtainium"), r"table = 'Unobtainium': must be one of"),
    (edited("impact.target", "moon"), r"impact\.target = 'moon': must name"),
    (edited("materials.aluminium.eta", "high"), r"materials\.aluminium\.eta = 'high': must be a number"),
    (edited("materials.aluminium.Q", 100.0), r"give exactly one of tau"),
    (edited("bodies.projectile.velocity", [1.0, 0, 0]), r"bodies\.projectile\.velocity: not allowed"),
    # geometry of the start
    (edited("bodies.projectile.center", [0.0, 0.0, 0.0]), r"bodies\.projectile\.center: not allowed"),
    (edited("impact.placement", "given",
            edited("bodies.projectile.center", [-0.01, 0.0, 0.0], edited("impact.gap", None, edited("impact.impact_parameter", None)))),
     r"bodies\.target and bodies\.projectile overlap at start"),
    (edited("impact.placement", "given",
            edited("bodies.projectile.center", [0.2, 0.0, 0.0], edited("impact.gap", None, edited("impact.impact_parameter", None)))),
     r"the projectile moves away from the target"),
    (edited("impact.impact_parameter", 1.0), r"impact\.impact_parameter = 1\.0: too large"),
    (edited("numerics.dt", 1e-6), r"numerics\.dt = 1e-06: too large: w0 dt = .* > 0\.5"),
]
def _direct_missing():
    d = direct_scene()
    del d["materials"]["aluminium"]["m"]
    return d


CASES.append((_direct_missing(), r"materials\.aluminium\.m: missing required key"))


@pytest.mark.parametrize("data,message", CASES, ids=[m[:40] for _, m in CASES])
def test_bad_input(data, message):
    with pytest.raises(SceneError, match=message):
        check(data)


def test_good_direct_material():
    _, placed, snap, num, derived = check(direct_scene())
    assert derived.materials["aluminium"].vs == pytest.approx(2500.0)


def test_user_dt_warnings():
    _, _, _, num, _ = check(edited("numerics.dt", 3.75e-8))   # w0 dt ~ 0.4
    assert any("w0 dt" in w for w in num.warnings)
    _, _, _, num, _ = check(edited("numerics.dt", 5e-9))
    assert num.warnings == [] and num.dt == 5e-9


def test_bad_toml(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[materials\n")
    with pytest.raises(SceneError, match="not valid TOML"):
        generate(p, tmp_path / "out")
    with pytest.raises(SceneError, match="scene file .*missing.toml"):
        generate(tmp_path / "missing.toml", tmp_path / "out")


def test_existing_run_refused(tmp_path, capsys):
    out = tmp_path / "run"
    scene = INPUTS / "small_test.toml"
    generate(scene, out)
    (out / "thermo.txt").write_text("old\n")
    with pytest.raises(SceneError, match=r"--out .*already holds a run .*use --force"):
        generate(scene, out)
    assert (out / "thermo.txt").read_text() == "old\n"     # nothing touched
    assert main(["generate", str(scene), "--out", str(out)]) == 2
    assert "already holds a run" in capsys.readouterr().err
    (out / "notes.txt").write_text("mine\n")
    generate(scene, out, force=True)
    assert not (out / "thermo.txt").exists()               # stale output removed
    assert (out / "notes.txt").read_text() == "mine\n"     # other files kept


def test_error_before_any_file(tmp_path):
    p = tmp_path / "s.toml"
    text = (INPUTS / "small_test.toml").read_text().replace("eta = 0.2", "eta = 2.0")
    p.write_text(text)
    assert main(["generate", str(p), "--out", str(tmp_path / "out")]) == 2
    assert not (tmp_path / "out").exists()
