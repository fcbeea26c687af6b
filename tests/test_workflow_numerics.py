"""The time-step rule, the run length and the neighbour settings."""
import math
from pathlib import Path

import pytest

from workflow.rundir import plan, settings_text
from workflow.scene import load_scene

INPUTS = Path(__file__).resolve().parent.parent / "inputs"


@pytest.fixture(scope="module")
def paper():
    scene = load_scene(INPUTS / "paper_test_case.toml")
    return scene, plan(scene)


def test_reference_time_step(paper):
    scene, (_, _, snap, num, _) = paper
    t_spring = 2 * math.pi * math.sqrt(0.0108 / 3.375e8)
    w0 = 1.5 * 3162.0 / (scene.numerics.contact_overlap * 0.018)
    assert num.t_spring_min == pytest.approx(t_spring)
    assert num.w0_max == pytest.approx(w0)
    assert num.dt_limits["spring"] == pytest.approx(t_spring / 50)
    x = scene.numerics.contact_w0_dt
    assert num.dt_limits["contact"] == pytest.approx(x / w0)
    assert num.dt_rule == pytest.approx(min(t_spring / 50, x / w0))
    assert num.dt <= num.dt_rule
    assert num.dt > 0.9 * num.dt_rule
    assert num.v_fast * num.dt < 0.05 * 0.02
    assert num.vmax == pytest.approx(1.5 * 3162.0)


def test_run_length_whole_intervals(paper):
    _, (_, _, _, num, _) = paper
    assert num.nsteps % num.snapshot_every == 0
    assert num.snapshot_every % num.thermo_every == 0
    assert num.nsteps * num.dt == pytest.approx(2e-3, rel=1e-12)
    assert num.thermo_every * num.dt <= 1e-6 * (1 + 1e-9)
    assert num.nsteps // num.snapshot_every == pytest.approx(20, abs=1)


def test_neighbour_settings(paper):
    _, (materials, _, _, num, _) = paper
    mat = materials["aluminium"]
    assert num.skin >= 4 * num.vmax * num.dt          # no fast element missed
    assert num.skin >= 0.2 * mat.l0
    assert num.comm_cutoff >= mat.lbar * 1.1 + num.skin
    assert num.comm_cutoff >= 2 * mat.r0 + num.skin
    assert num.neighbor_style == "nsq"                # 527 elements


def test_neighbor_style_bin_for_large_systems():
    import dataclasses
    scene = load_scene(INPUTS / "paper_test_case.toml")
    scene = dataclasses.replace(scene, numerics=dataclasses.replace(
        scene.numerics, nsq_max_atoms=100))
    assert plan(scene)[3].neighbor_style == "bin"


def test_settings_file(paper):
    scene, (_, _, _, num, _) = paper
    text = settings_text(scene, num)
    values = {ln.split()[1]: ln.split()[3] for ln in text.splitlines()
              if ln.startswith("variable")}
    assert set(values) == {"dt", "nsteps", "thermo_every", "snapshot_every", "skin",
                           "neighbor_style", "comm_cutoff", "vmax", "overlap", "contact_method",
                           "substeps", "seed",
                           "check_every", "checkpoint_every", "checkpoint_wall", "l0_min",
                           "halt_move_fraction",
                           "stable_step_length", "dt_rule", "energy_tolerance",
                           "auto_stop", "settle_samples", "settle_epair", "energy_floor"}
    assert float(values["dt"]) == num.dt
    assert int(values["nsteps"]) == num.nsteps
    assert float(values["checkpoint_wall"]) == num.checkpoint_wall_s == 600.0    # the default
    assert all(ln.split()[2] == "index" for ln in text.splitlines()
               if ln.startswith("variable"))
