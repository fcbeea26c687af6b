"""`python -m workflow generate`: the run directory before LAMMPS runs, and
the progress parser of the runner."""
import io
import json
from pathlib import Path
import subprocess
import sys

import pytest

from workflow.datafile import read_data
from workflow.runner import Progress, lammps_command, last_step, read_thermo
from rundir.formats import RunFileError, read_thermo_ends

REPO = Path(__file__).resolve().parent.parent


def test_generate_writes_run_directory(tmp_path):
    out = tmp_path / "paper"
    res = subprocess.run([sys.executable, "-m", "workflow", "generate",
                          "inputs/paper_test_case.toml", "--out", str(out)],
                         cwd=REPO, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert "527 elements, 1354 bonds" in res.stdout
    assert sorted(p.name for p in out.iterdir() if p.name != ".lock") == sorted(
        ["scene.toml", "derived.json", "derivation.txt", "system.data",
         "settings.in", "impact.in"])
    assert (out / "scene.toml").read_text() == (REPO / "inputs/paper_test_case.toml").read_text()
    assert (out / "impact.in").read_text() == (REPO / "inputs/impact.in").read_text()
    derived = json.loads((out / "derived.json").read_text(),
                         parse_constant=lambda c: pytest.fail(f"non-JSON {c}"))
    assert derived["units"] == "si"
    assert derived["materials"]["aluminium"]["k"] == pytest.approx(3.375e8)
    text = (out / "derivation.txt").read_text()
    for eq in ("(2)", "(3)", "(4)", "(6)", "(7)", "T_spring", "w0", "skin"):
        assert eq in text
    snap, extra = read_data(out / "system.data")
    assert snap.N == derived["system"]["atoms"] == 527
    assert len(snap.bonds) == derived["system"]["bonds"]
    settings = {ln.split()[1]: ln.split()[3] for ln in
                (out / "settings.in").read_text().splitlines() if ln.startswith("variable")}
    assert float(settings["dt"]) == derived["numerics"]["dt"]
    assert int(settings["nsteps"]) == derived["numerics"]["nsteps"]


def test_run_command_line(tmp_path):
    lmp = tmp_path / "lmp"
    cmd = lammps_command(tmp_path, 2, driver=lmp)
    assert cmd[:3] == ["mpirun", "-np", "2"]
    i = cmd.index(str(lmp))
    # LAMMPS starts in the run directory and sees names relative to it only
    assert cmd[i + 1:i + 5] == ["-in", "impact.in", "-log", "log.lammps"]
    j = cmd.index("run_dir")
    assert cmd[j - 1:j + 2] == ["-var", "run_dir", "."]
    assert [a for a in cmd if str(tmp_path) in a] == [str(lmp)]
    assert "--oversubscribe" in lammps_command(tmp_path, 64, driver=lmp)


def test_progress_from_thermo(tmp_path):
    th = tmp_path / "thermo.txt"
    th.write_text("# step time_s ke_J pe_J etotal_J bonds_left bonds_broken\n"
                  "0 0 10 0 10 100 0\n100 1e-6 9 0 9 97 3\n200 2e-6 8 0 8 95 5\n"
                  "300 3e-6 8")                  # partial line being written
    rows = read_thermo(th)
    assert rows["step"].tolist() == [0, 100, 200]
    buf = io.StringIO()
    p = Progress(th, nsteps=1000, dt=1e-8, stream=buf)
    p.first = (p.t0, 0)
    line = p.line(p.t0 + 2.0, rows.iloc[-1])
    assert "step 200/1000" in line and "100 steps/s" in line
    assert "bonds broken 5" in line and "ETA 8 s" in line and "20.0 %" in line
    p.poll(force=True)
    assert "bonds broken 5" in buf.getvalue()


def test_thermo_ends_without_the_rows_between(tmp_path):
    th = tmp_path / "thermo.txt"
    assert read_thermo_ends(th) == (None, None)            # not written yet
    th.write_text("# step time_s ke_J pe_J etotal_J bonds_left bonds_broken\n0 0 10")
    assert read_thermo_ends(th) == (None, None)            # the first row half written
    rows = "".join(f"{100 * i} {i}e-6 {10 - i} 0 {10 - i} {100 - i} {i}\n" for i in range(400))
    th.write_text("# step time_s ke_J pe_J etotal_J bonds_left bonds_broken\n" + rows + "40000 4e-4 7")
    first, last = read_thermo_ends(th, tail_bytes=256)     # the last rows beyond the first 256 bytes
    assert first == dict(step=0, time_s=0.0, ke_J=10.0, pe_J=0.0, etotal_J=10.0,
                         bonds_left=100.0, bonds_broken=0.0)
    assert last["step"] == 39900 and last["bonds_broken"] == 399.0 and last["ke_J"] == -389.0
    assert last_step(th) == 39900
    with open(th, "ab") as fh:               # a long unterminated tail (NUL padding)
        fh.write(b"\0" * 5000)
    assert read_thermo_ends(th, tail_bytes=256)[1]["step"] == 39900
    th.write_text("# step time_s ke_J pe_J etotal_J bonds_left bonds_broken\n0 0 10 0 10 100 0\n"
                  "100 1e-6 nan 0 9 97 3\n")
    with pytest.raises(RunFileError, match=r"thermo.txt: last row '100 1e-6 nan 0 9 97 3': 7 finite"):
        read_thermo_ends(th)
    assert last_step(th) == 0                              # the run's end says more
    th.write_text("# step ke_J\n0 1\n")
    with pytest.raises(RunFileError, match=r"header lacks column\(s\) \['time_s', 'pe_J'\]"):
        read_thermo_ends(th)
