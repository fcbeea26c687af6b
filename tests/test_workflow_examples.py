"""Every shipped scene works with every command: with --set, as an ensemble,
in a sweep and under qstar. Each builds every member's run directory in
memory (all a command checks before LAMMPS starts); generate writes one,
and a mask scene's directory holds its mask (issue 21)."""
from pathlib import Path

import pytest

import commands
from workflow.limits import DEFAULT_LIMITS
from workflow.overrides import scene_data
from workflow.rundir import plan
from workflow.sweep import Study, ensemble_spec, parse_sweep, read_toml
from workflow.sweep.spec import _expand

REPO = Path(__file__).resolve().parents[1]
SCENES = sorted(p for p in (REPO / "inputs").glob("*.toml") if "sweep" not in p.name)
SWEEPS = sorted((REPO / "inputs").glob("*sweep*.toml"))


def _planned(study_spec, tmp_path):
    """Every member's plan, as a worker would build it."""
    ctx = Study(tmp_path / "study", study_spec).context()
    return [plan(ctx.member_scene(m), DEFAULT_LIMITS) for m in study_spec.members()]


@pytest.mark.parametrize("scene", SCENES, ids=lambda p: p.stem)
def test_generate_with_set(scene, tmp_path):
    out = tmp_path / "run"
    res = commands.workflow("generate", scene, "--out", out, "--set", "impact.speed=2000")
    assert res.returncode == 0, res.stderr
    for shape_file in sorted({m["file"] for m in _masks(out)}):
        assert (out / shape_file).read_bytes() == (scene.parent / shape_file).read_bytes()


def _masks(run_dir):
    import json
    derived = json.loads((run_dir / "derived.json").read_text())
    found = []

    def walk(obj):
        if isinstance(obj, dict):
            if "sha256" in obj and "file" in obj:
                found.append(obj)
            for v in obj.values():
                walk(v)
        elif isinstance(obj, list):
            for v in obj:
                walk(v)
    walk(derived)
    return found


@pytest.mark.parametrize("scene", SCENES, ids=lambda p: p.stem)
def test_as_an_ensemble_a_sweep_and_a_qstar_search(scene, tmp_path):
    data, text, parsed = scene_data(scene)
    ensemble = ensemble_spec(data, text, 2, base_dir=parsed.base_dir)
    assert len(_planned(ensemble, tmp_path / "e")) == 2
    sweep = parse_sweep({"axes": {"impact.speed": [1500.0, 2500.0]}}, base=data, base_source=text,
                        base_dir=parsed.base_dir)
    assert len(_planned(sweep, tmp_path / "s")) == 2
    qstar = _expand("Q* search", data, text, [("q00", {"impact.speed": 1800.0}, 2)], 1e-6,
                    DEFAULT_LIMITS, False, parsed.base_dir)
    assert len(_planned(qstar, tmp_path / "q")) == 2


@pytest.mark.parametrize("sweep", SWEEPS, ids=lambda p: p.stem)
def test_shipped_sweeps_plan_every_member(sweep, tmp_path):
    data, _ = read_toml(sweep, "sweep file", DEFAULT_LIMITS)
    spec = parse_sweep(data, base_dir=str(sweep.parent)) if "scene" in data else None
    if spec is None:     # a sweep file for --scene: with the small test
        base, text, parsed = scene_data(REPO / "inputs" / "small_test.toml")
        spec = parse_sweep(data, base=base, base_source=text, base_dir=parsed.base_dir)
    assert _planned(spec, tmp_path)
