"""[numerics] contact_method: the time-step rule of each method, the deck's
switch between pair_style hardcore/inelastic ("spring"), hardcore/impulse
("impulse") and hardcore/inelastic in substeps of fix nve/subcycle
("subcycle"), and runs through the workflow with the impulse method:
complete, validated, the same catalog on one and two ranks, auto-stop
from the new style's diagnostics, resume from a checkpoint; and with the
subcycle method: complete, validated, resumed, on one and two ranks."""
import json
import math
import os
import subprocess

import numpy as np
import pytest

import commands
import scenes
from workflow.errors import SceneError
from workflow.rundir import plan

REPO = scenes.REPO
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
           OMPI_MCA_rmaps_base_oversubscribe="1")
PAPER = REPO / "inputs" / "paper_test_case.toml"


def paper(**numerics):
    import tomllib
    data = tomllib.loads(PAPER.read_text())
    data["numerics"].update(numerics)
    return data


def settings_value(p, name):
    for line in p.files["settings.in"].splitlines():
        parts = line.split()
        if len(parts) >= 4 and parts[0] == "variable" and parts[1] == name:
            return parts[3]
    raise KeyError(name)


def test_spring_rule_unchanged():
    # docs/model.md section 3: dt = 1.813e-8 s, 110,292 steps
    p = plan(paper(contact_method="spring"))
    num = p.numerics
    assert num.contact_method == "spring"
    assert num.dt_limits["contact"] == pytest.approx(0.2 / num.w0_max, rel=1e-12)
    assert num.nsteps == 110292
    assert settings_value(p, "contact_method") == "spring"


def test_impulse_rule_is_the_closing_of_a_pair_at_vmax():
    p = plan(paper(contact_method="impulse", impulse_move_fraction=0.05))
    num = p.numerics
    vmax = 1.5 * 3162.0
    d = 0.018
    assert num.vmax == pytest.approx(vmax)
    assert num.dt_limits["contact"] == pytest.approx(0.05 * d / vmax, rel=1e-12)
    # the contact limit is still the smallest; whole snapshot intervals
    assert num.dt <= num.dt_limits["contact"] and num.dt > 0.95 * num.dt_limits["contact"]
    assert num.nsteps == math.ceil(2e-3 / num.dt - 1e-9)
    assert settings_value(p, "contact_method") == "impulse"
    # the data file names the pair style its coefficients are for
    assert "PairIJ Coeffs # hardcore/impulse" in p.files["system.data"]
    assert "PairIJ Coeffs # hardcore/inelastic" in plan(paper(contact_method="spring")).files["system.data"]
    text = p.files["derivation.txt"]
    assert "contact (impulse) 0.05 d_min/vmax" in text and "hard cores (contact_method = impulse)" in text
    # the stop message's stable step: the same closing per step at v_ref
    assert num.stable_step_length == pytest.approx(0.05 * d / 1.5, rel=1e-12)


def test_impulse_has_no_contact_stability_limit_but_warns_on_coarse_steps():
    # w0 dt = 5 would be refused with springs
    p = plan(paper(contact_method="impulse", dt=1.0e-7))
    assert not any("w0 dt" in w for w in p.numerics.warnings)
    with pytest.raises(SceneError, match="w0 dt"):
        plan(paper(contact_method="spring", dt=1.0e-7))
    p = plan(paper(contact_method="impulse", dt=2.5e-6))
    assert any("close by" in w and "d per step" in w for w in p.numerics.warnings)


def test_subcycle_rule_is_the_closing_of_a_pair_and_substeps_for_the_springs():
    p = plan(paper(contact_method="subcycle"))
    num = p.numerics
    vmax, d = 1.5 * 3162.0, 0.018
    assert num.dt_limits["contact"] == pytest.approx(0.1 * d / vmax, rel=1e-12)
    assert num.nsteps == 6000
    # substeps: each within the springs' own limit w0 h <= contact_w0_dt
    assert num.substeps == math.ceil(num.dt * num.w0_max / 0.2)
    assert num.w0_max * num.dt / num.substeps <= 0.2 < num.w0_max * num.dt / (num.substeps - 1)
    assert settings_value(p, "contact_method") == "subcycle"
    assert settings_value(p, "substeps") == str(num.substeps)
    assert settings_value(plan(paper()), "substeps") == "1"
    assert "PairIJ Coeffs # hardcore/inelastic" in p.files["system.data"]
    assert "fix nve/subcycle" in p.files["derivation.txt"]
    # stiffer cores cost substeps, not steps
    stiff = plan(paper(contact_method="subcycle", contact_overlap=0.00625)).numerics
    assert stiff.nsteps == num.nsteps and stiff.substeps == math.ceil(stiff.dt * stiff.w0_max / 0.2)


@pytest.mark.parametrize("key, value, message", [
    ("contact_method", "springs", "must be one of 'spring', 'impulse', 'subcycle'"),
    ("contact_method", 1, "must be one of 'spring', 'impulse', 'subcycle'"),
    ("impulse_move_fraction", 0.0, "must be in (0, 0.5]"),
    ("impulse_move_fraction", 0.7, "must be in (0, 0.5]"),
    ("subcycle_move_fraction", 0.0, "must be in (0, 0.5]"),
    ("subcycle_move_fraction", 0.7, "must be in (0, 0.5]"),
])
def test_bad_values_are_one_line_errors(key, value, message):
    with pytest.raises(SceneError) as err:
        plan(paper(**{key: value}))
    text = str(err.value)
    assert f"numerics.{key}" in text and message in text and "\n" not in text


def workflow(*args):
    return commands.workflow(*args, env=ENV)


def small(tmp_path, name, **changes):
    data = scenes.edited(scenes.load(), **{"numerics.contact_method": "impulse", **changes})
    return scenes.write(tmp_path / f"{name}.toml", data)


def catalog(run):
    return np.genfromtxt(run / "fragments.csv", delimiter=",", names=True)


def cut_back_to_first_checkpoint(out, cut):
    """A copy of the finished run ``out`` in ``cut`` as a killed run would
    leave it at its first checkpoint (the later ones and final.restart
    gone); returns ``out``'s run.json."""
    info = json.loads((out / "run.json").read_text())
    kept = sorted(int(n.split(".")[1]) for n in os.listdir(out) if n.startswith("checkpoint."))
    assert kept
    subprocess.run(["cp", "-r", str(out), str(cut)], check=True)
    (cut / "final.restart").unlink()
    for step in kept[1:]:
        (cut / f"checkpoint.{step}.restart").unlink()
    from rundir.atomic import atomic_write_json
    atomic_write_json(cut / "run.json", dict(info, state="killed", detail="test"))
    return info


def broken(text):
    """The broken bonds of a break record, sorted (step and time left out)."""
    return sorted(tuple(ln.split()[2:4]) for ln in text.splitlines() if not ln.startswith("#"))


@pytest.mark.lammps
@pytest.mark.mpi
def test_impulse_run_on_one_and_two_ranks(tmp_path):
    scene = small(tmp_path, "s", **{"numerics.auto_stop": False})
    runs = {}
    for np_ in (1, 2):
        out = tmp_path / f"np{np_}"
        res = workflow("run", scene, "--out", out, "--np", np_, "--no-figures")
        assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
        info = json.loads((out / "run.json").read_text())
        assert info["state"] == "complete"
        summary = json.loads((out / "summary.json").read_text())
        assert summary["validation"]["ok"], summary["validation"]
        log = (out / "log.lammps").read_text()
        assert "pair_style hardcore/impulse" in log and "WARNING" not in log
        runs[np_] = (summary, catalog(out), (out / "breaks.txt").read_text())
    (s1, c1, b1), (s2, c2, b2) = runs[1], runs[2]
    assert s1["bonds_broken"] > 10
    # two ranks sum the bond forces in another order: round-off, which the
    # fragmentation amplifies (docs/reproducibility.md), so the runs agree
    # as two members of an ensemble do, not bit for bit: nearly the same
    # bonds break, the catalogs have the same mass and nearly the same sizes
    pairs = [{tuple(sorted(ln.split()[2:4])) for ln in b.splitlines() if not ln.startswith("#")}
             for b in (b1, b2)]
    assert len(pairs[0] ^ pairs[1]) <= 0.1 * len(pairs[0])
    assert abs(s1["n_fragments"] - s2["n_fragments"]) <= max(2, 0.1 * s1["n_fragments"])
    assert np.sum(c1["mass_kg"]) == pytest.approx(np.sum(c2["mass_kg"]), rel=1e-12)
    assert c1["n_elements"].max() == pytest.approx(c2["n_elements"].max(), rel=0.1)


@pytest.mark.lammps
def test_impulse_run_settles_and_resumes(tmp_path):
    # long enough to settle (the settle time is 4 transits of the target)
    scene = small(tmp_path, "long", **{"numerics.duration": 2.0e-3,
                                       "output.checkpoint_interval": 1.0e-4})
    out = tmp_path / "run"
    res = workflow("run", scene, "--out", out, "--no-analysis")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    info = json.loads((out / "run.json").read_text())
    assert info["state"] == "settled", info
    derived = json.loads((out / "derived.json").read_text())["numerics"]
    assert info["steps"] < derived["nsteps"]
    # a copy cut back to its first checkpoint resumes to the same end
    cut = tmp_path / "cut"
    cut_back_to_first_checkpoint(out, cut)
    res = workflow("resume", cut, "--no-analysis")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    again = json.loads((cut / "run.json").read_text())
    # the settle window starts again at a resume, so it may end later
    assert again["state"] == "settled" and again["steps"] >= info["steps"]
    assert broken((cut / "breaks.txt").read_text()) == broken((out / "breaks.txt").read_text())


@pytest.mark.lammps
@pytest.mark.mpi
def test_subcycle_run_completes_validates_and_resumes(tmp_path):
    scene = small(tmp_path, "sub", **{"numerics.contact_method": "subcycle",
                                      "numerics.auto_stop": False,
                                      "numerics.duration": 2.0e-4,
                                      "output.checkpoint_interval": 5.0e-5})
    runs = {}
    for np_ in (1, 2):
        out = tmp_path / f"np{np_}"
        res = workflow("run", scene, "--out", out, "--np", np_, "--no-figures")
        assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
        summary = json.loads((out / "summary.json").read_text())
        assert summary["validation"]["ok"], summary["validation"]
        assert summary["bonds_broken"] > 10
        log = (out / "log.lammps").read_text()
        assert "fix             integrate all nve/subcycle" in log and "WARNING" not in log
        runs[np_] = (summary, catalog(out))
    # as for impulse: two ranks sum in another order, so members of one ensemble
    (s1, c1), (s2, c2) = runs[1], runs[2]
    assert abs(s1["n_fragments"] - s2["n_fragments"]) <= max(2, 0.1 * s1["n_fragments"])
    assert np.sum(c1["mass_kg"]) == pytest.approx(np.sum(c2["mass_kg"]), rel=1e-12)
    # cut back to the first checkpoint, resumed to the same end: the same bonds break
    out = tmp_path / "np1"
    cut = tmp_path / "cut"
    cut_back_to_first_checkpoint(out, cut)
    res = workflow("resume", cut, "--np", 1, "--no-analysis")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    assert json.loads((cut / "run.json").read_text())["state"] == "complete"
    assert broken((cut / "breaks.txt").read_text()) == broken((out / "breaks.txt").read_text())
