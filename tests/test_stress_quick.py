"""Quick subset of the stability stress test (make stress), each run-time
check firing with its message, and the auto-stop ending a run early with
the same fragment catalog."""
import json
import re

import pytest

from benchmarks import stress

pytestmark = [pytest.mark.lammps, pytest.mark.stress]


def _driver_or_skip():
    from workflow.errors import EnvironmentProblem
    from workflow.runner import find_driver
    try:
        return find_driver()
    except EnvironmentProblem as exc:  # the driver is missing
        pytest.skip(str(exc))


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    _driver_or_skip()
    return tmp_path_factory.mktemp("stress")


@pytest.mark.mpi
@pytest.mark.parametrize("case", stress.matrix(quick=True), ids=lambda c: c["name"])
def test_quick_matrix_case(case, workdir):
    rec = stress.run_case(case, workdir)
    assert rec["outcome"] == "ok" and rec["state"] == "complete", rec
    # the validation's round-off bound: about 4e-12 for 2000 steps of 224 elements
    assert rec["momentum"] <= rec["momentum_tolerance"] < 1e-10
    assert rec["energy_rise"] <= rec["energy_tolerance"]
    assert rec["bond_ratio_max"] <= 1 + 1e-6
    assert rec["lost"] == 0


def _stopped(workdir, case):
    rec = stress.run_case(case, workdir)
    run = workdir / case["name"]
    info = json.loads((run / "run.json").read_text())
    assert rec["outcome"] == "detected" and rec["state"] == "stopped", rec
    assert info["exit_status"] == 3 and info["end"] == "stopped" and rec["limit"] == info["limit"]
    assert not (run / "final.restart").exists()     # no fragments produced
    return info["end_message"]


@pytest.mark.mpi
def test_move_limit_stops_with_stable_time_step(workdir):
    # twice the rule's time step against a move limit of 0.002 l0 (the rule
    # keeps the projectile's move near 0.003 l0 per step)
    msg = _stopped(workdir, stress.make_case("move", "t", dt_factor=2.0,
                                             halt_move_fraction=0.002))
    assert json.loads((workdir / "move" / "run.json").read_text())["limit"] == "move"
    assert "STOPPED (move limit)" in msg
    assert "above halt_move_fraction = 0.002" in msg
    m = re.search(r"stable time step for this speed is dt <= (\S+) s \(this run used (\S+) s\)", msg)
    # the suggested step keeps the fastest element within 0.002 l0 per step:
    # about a third of the one used
    assert m and float(m.group(1)) < float(m.group(2)) / 2


@pytest.mark.mpi
def test_energy_rise_stops(workdir):
    # dashpots with tau = 1.6e-8 s integrated with dt = 3e-8 s > tau: unstable
    msg = _stopped(workdir, stress.make_case("energy", "t", tau=0.002, dt=3e-8))
    assert json.loads((workdir / "energy" / "run.json").read_text())["limit"] == "energy"
    assert "STOPPED (energy rise)" in msg
    assert "above energy_tolerance = 0.02" in msg
    assert "use a shorter time step" in msg


def test_nan_energy_stops(workdir):
    from workflow.launch import launch
    from workflow.rundir import generate
    from workflow.runner import lammps_command
    case = stress.make_case("nan", "t")
    out = workdir / "nan"
    generate(case["scene"], out, force=True)
    # an infinite velocity: positions become inf, bond lengths NaN
    data = (out / "system.data").read_text()
    i = data.index("Velocities\n\n") + len("Velocities\n\n")
    j = data.index("\n", i)
    (out / "system.data").write_text(data[:i] + "1 1e999 0 0" + data[j:])
    cmd = lammps_command(out, 1, extra_vars={"thermo_every": 1, "check_every": 1})
    done = launch(cmd, cwd=out, timeout=60)     # started in the run directory, as the workflow does
    assert done.returncode == 3, done.describe()
    assert "impact.in: STOPPED (NaN) at step 1" in (out / "log.lammps").read_text()


def test_damping_limit_in_rule():
    from workflow.rundir import plan
    case = stress.make_case("damp", "t", tau=0.01)
    num = plan(case["scene"]).numerics
    tau = 0.01 * 0.02 / 2500.0
    assert num.dt_limits["damping"] == pytest.approx(0.05 * tau)
    assert num.dt <= 0.05 * tau


@pytest.mark.mpi
def test_auto_stop_same_catalog(workdir):
    from analysis import run_analysis
    runs = {}
    for auto in (True, False):
        case = stress.make_case(f"settle_{auto}", "t", duration=3e-4,
                                auto_stop=auto, settle_time=5e-5)
        rec = stress.run_case(case, workdir)
        assert rec["outcome"] == "ok", rec
        run = workdir / case["name"]
        info = json.loads((run / "run.json").read_text())
        runs[auto] = (info, run_analysis(run, figures=False))
    (info_a, sum_a), (info_f, sum_f) = runs[True], runs[False]
    assert info_a["end"] == "settled" and info_f["end"] == "duration"
    assert info_a["steps"] < 0.8 * info_f["steps"]
    assert info_f["steps"] == info_f["nsteps_planned"]
    for key in ("n_fragments", "largest_fraction", "n_by_size"):
        assert sum_a[key] == sum_f[key], key


def test_time_step_beyond_the_contact_limit_is_refused(tmp_path):
    from rundir.styles import W0_DT_MAX
    rec = stress.run_case(stress.make_case("beyond", "t", dt_factor=1.2 * stress.LIMIT_FACTOR), tmp_path)
    assert rec["outcome"] == "detected" and rec["state"] == "refused", rec
    assert rec["reason"].startswith("refused: numerics.dt = ")
    assert f"> {W0_DT_MAX}" in rec["reason"]
    assert not (tmp_path / "beyond").exists()      # nothing written
