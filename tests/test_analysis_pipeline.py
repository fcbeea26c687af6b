"""run_analysis / python -m analysis on a hand-built run directory."""

import json
import os

import numpy as np
import pandas as pd
import pytest

import commands
from analysis import CATALOG_COLUMNS, SUMMARY_KEYS, RunFileError, run_analysis
from analysis.pipeline import FIGURES, PICTURES
from analysis.testing import write_tiny_run
from rundir.exits import ExitStatus
from rundir import RunDir

ISSUE_COLUMNS = ["fragment_id", "n_elements", "mass_kg", "x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s",
                 "speed_m_s", "azimuth_deg", "elevation_deg"]
ISSUE_KEYS = ["n_elements", "n_fragments", "largest_fraction", "second_fraction", "n_by_size",
              "median_speed_m_s", "speed_p90_m_s", "kinetic_energy_ratio_final", "bonds_initial",
              "bonds_broken", "mass_power_law", "wall_time_s", "steps"]


@pytest.fixture
def run(tmp_path):
    d = tmp_path / "run"
    return d, write_tiny_run(d)


def test_outputs_of_the_tiny_run(run):
    d, ref = run
    summary = run_analysis(d)
    cat = pd.read_csv(d / "fragments.csv")
    assert list(cat.columns)[:12] == ISSUE_COLUMNS and list(cat.columns) == CATALOG_COLUMNS
    assert cat["n_elements"].tolist() == [5, 3, 1]
    assert cat["mass_kg"].tolist() == [5.0, 6.0, 2.0]
    np.testing.assert_allclose(cat.loc[1, ["vx_m_s", "vy_m_s", "vz_m_s"]].to_numpy(float), [1, 1, 1], rtol=1e-6)
    np.testing.assert_allclose(cat.loc[0, ["vx_m_s", "vy_m_s", "vz_m_s"]].to_numpy(float), [-1, -0.2, 0],
                               rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(cat.loc[1, "azimuth_deg"], 45.0, atol=1e-4)

    on_disk = json.loads((d / "summary.json").read_text())
    assert on_disk == summary and list(on_disk) == SUMMARY_KEYS
    assert SUMMARY_KEYS[:len(ISSUE_KEYS)] == ISSUE_KEYS
    assert summary["future_contacts"] is None    # no core radii in this derived.json
    assert summary["n_elements"] == 9 and summary["n_fragments"] == 3
    assert summary["largest_fraction"] == pytest.approx(6 / 13)
    assert summary["second_fraction"] == pytest.approx(5 / 13)
    assert summary["n_by_size"] == {"1": 1, "3": 1, "5": 1}
    speeds = np.array([np.hypot(1, 0.2), np.sqrt(3), np.sqrt(0.25 + 6.25 + 9)])
    assert summary["median_speed_m_s"] == pytest.approx(np.median(speeds), rel=1e-6)
    assert summary["speed_p90_m_s"] == pytest.approx(np.percentile(speeds, 90), rel=1e-6)
    assert summary["kinetic_energy_ratio_final"] == pytest.approx(0.25)  # ke 10 -> 2.5, pe 0
    assert summary["bonds_initial"] == 8 and summary["bonds_broken"] == 2
    assert summary["steps"] == 100 and summary["wall_time_s"] == 1.5
    assert summary["run_state"] == "complete" and summary["final"] is True
    pl = summary["mass_power_law"]
    # no fragment is lighter than 10 % of the total mass: nothing to fit
    assert pl["exponent"] is None and pl["uncertainty"] is None and "no fragment lighter" in pl["reason"]

    checks = json.loads((d / "checks.json").read_text())
    assert checks["fragments_implied_by_breaks"] == 3 and checks["breaks_recorded"] == 2
    assert checks["catalog_mass_kg"] == pytest.approx(13.0)
    assert checks["run_state"] == "complete" and checks["final"] is True
    np.testing.assert_allclose(checks["catalog_momentum_kg_m_s"], 0, atol=1e-5)
    for name in FIGURES:
        assert (d / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for name in PICTURES:
        assert not (d / name).exists()  # only when asked for
    assert not list(d.glob(".*.tmp"))  # no temporary files left behind
    umask = os.umask(0)
    os.umask(umask)
    assert (d / "summary.json").stat().st_mode & 0o777 == 0o666 & ~umask  # not mkstemp's 0600
    # without figures: the same tables, and no figure of the older analysis
    tables = {n: (d / n).read_bytes() for n in ("fragments.csv", "summary.json", "checks.json")}
    assert run_analysis(d, figures=False) == summary
    assert {n: (d / n).read_bytes() for n in tables} == tables
    assert not [n for n in FIGURES if (d / n).exists()]


def test_running_twice_gives_identical_tables(run):
    """Nothing depends on the clock (the figures and pictures too: the slow
    test below)."""
    d, _ = run
    names = ["fragments.csv", "summary.json", "checks.json", "size_distribution.csv",
             "mass_speed.csv", "fragments.dump", "fragment_labels.csv"]
    run_analysis(d, figures=False)
    first = {n: (d / n).read_bytes() for n in names}
    run_analysis(d, figures=False)
    assert {n: (d / n).read_bytes() for n in names} == first


@pytest.mark.slow
def test_running_twice_gives_identical_outputs(run):
    d, _ = run
    run_analysis(d, pictures=True)
    first = {p.name: p.read_bytes() for p in sorted(d.iterdir())}
    run_analysis(d, pictures=True)
    second = {p.name: p.read_bytes() for p in sorted(d.iterdir())}
    assert first.keys() == second.keys()
    for name in ["fragments.csv", "summary.json", "checks.json"] + FIGURES + PICTURES:
        assert first[name] == second[name], name


def test_power_law_entry_on_many_fragments(tmp_path):
    # one remnant of 60 elements plus 40 singles, 10 pairs and 4 triples
    from analysis.testing import write_run_dir

    sizes = [60] + [1] * 40 + [2] * 10 + [3] * 4
    ids, bonds, start = [], [], 1
    for s in sizes:
        block = list(range(start, start + s))
        ids += block
        bonds += [[a, a + 1] for a in block[:-1]]
        start += s
    n = len(ids)
    rng = np.random.default_rng(0)
    x = rng.random((n, 3))
    v = rng.normal(size=(n, 3))
    run_dir = write_run_dir(tmp_path / "r", np.array(ids), [1] * n, {1: 0.5}, np.array([x, x + v]),
                            np.array([v, v]), np.array(bonds), np.array(bonds), steps=(0, 10))
    s = run_analysis(run_dir, figures=False)
    pl = s["mass_power_law"]
    assert s["n_fragments"] == 55
    assert pl["n_min_elements"] == 1 and pl["n_max_elements"] == 3 and pl["n_fragments_fit"] == 54
    assert pl["m_min_kg"] == 0.5 and pl["m_max_kg"] == 1.5
    assert pl["exponent"] > 0 and pl["uncertainty"] > 0 and pl["reason"] is None


def test_pictures_when_asked(run):
    from PIL import Image

    d, _ = run
    run_analysis(d, pictures=True, figures=False)
    assert (d / "snapshots.png").stat().st_size > 1000
    with Image.open(d / "impact.gif") as gif:
        assert gif.n_frames == 3
    assert not [p for p in d.iterdir() if p.name.startswith(".")]


def test_command_line(run):
    """As a user runs it, in a new interpreter (the figures of the command
    line: tests/test_analysis_runstate.py)."""
    d, _ = run
    out = commands.in_new_process("analysis", d, "--no-figures")
    assert out.returncode == 0, out.stderr
    assert "3 fragments of 9 elements" in out.stdout
    assert (d / "summary.json").exists() and not (d / "sheet.png").exists()
    (d / "dump.bonds").unlink()
    out = commands.analysis(d)
    assert out.returncode == ExitStatus.INVALID_INPUT == 2
    assert out.stderr == f"analysis: error: {d / 'dump.bonds'}: file is missing\n"


def test_truncated_dump_at_a_snapshot_boundary_is_caught(run):
    d, _ = run
    text = (d / "dump.atoms").read_text()
    (d / "dump.atoms").write_text(text[:text.rindex("ITEM: TIMESTEP")])  # last snapshot lost
    with pytest.raises(RunFileError, match=r"dump.atoms: last snapshot is at step 50 but run.json says"):
        run_analysis(d, figures=False)


def test_thermo_that_ends_before_the_run_is_caught(run):
    """A thermo.txt whose last row is not the run's last step (another
    run's, or cut at a line boundary): named, not analysed."""
    d, _ = run
    lines = (d / "thermo.txt").read_text().splitlines(keepends=True)
    (d / "thermo.txt").write_text("".join(lines[:-1]))
    last = int(lines[-2].split()[0])
    with pytest.raises(RunFileError, match=rf"thermo.txt: last row is at step {last} but run.json says"):
        run_analysis(d, figures=False)


def test_thermo_from_log_when_thermo_txt_is_missing(run):
    d, _ = run
    (d / "thermo.txt").unlink()
    (d / "log.lammps").write_text(
        "   Step          Time          KinEng         PotEng         TotEng\n"
        "0 0 10 0 10\n50 0.005 5 0 5\n100 0.01 2.5 0 2.5\nLoop time of 0.1 on 1 procs for 100 steps\n")
    assert run_analysis(d, figures=False)["kinetic_energy_ratio_final"] == pytest.approx(0.25)
    (d / "log.lammps").unlink()
    with pytest.raises(FileNotFoundError, match="thermo.txt: file is missing"):
        run_analysis(d, figures=False)


def test_missing_run_directory(tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere: run directory is missing"):
        run_analysis(tmp_path / "nowhere", figures=False)


def test_stages_write_nothing_before_write(tmp_path):
    """RunAnalysis in stages: loading and cataloguing read the run and write
    nothing; the summary is the one run_analysis writes."""
    from analysis.pipeline import RunAnalysis
    d = tmp_path / "run"
    write_tiny_run(d)
    before = sorted(p.name for p in d.iterdir())
    stages = RunAnalysis(d).load().catalog()
    assert list(stages.results.catalog["n_elements"]) == [5, 3, 1]
    assert stages.results.last_step == 100 and stages.results.final
    summary = stages.summarise().results.summary
    assert sorted(p.name for p in d.iterdir()) == before
    assert summary.as_document() == run_analysis(d, figures=False)
    assert summary == RunDir(d).summary()    # the record read back is the record written


def test_the_sheet_is_pasted_from_the_figures_panels(tmp_path):
    """sheet.png is the six panels of SHEET_PANELS cut out of the figures
    as drawn (each a part of its figure, with ink), beside the summary."""
    from PIL import Image
    from analysis.figures import DPI, SHEET_DPI, SHEET_PANELS
    from analysis.pipeline import RunAnalysis
    d = tmp_path / "run"
    write_tiny_run(d)
    stages = RunAnalysis(d).load().catalog().summarise().write()
    panels = {}
    from analysis.figures import write_figures, write_sheet
    r = stages.results
    write_figures(d, r.thermo, r.e0, r.catalog, r.fit, 1.0, panels=panels)
    for row in SHEET_PANELS:
        for name, index in row:
            panel = panels[(name, index)]
            with Image.open(d / name) as figure:
                assert panel.width <= figure.width and panel.height <= figure.height
                if name == SHEET_PANELS[1][1][0]:    # one of four axes
                    assert panel.width < figure.width and panel.height < figure.height
            assert panel.convert("L").getextrema()[0] < 128    # drawn, not blank
    write_sheet(d / "sheet.png", "t", RunDir(d).summary(), panels)
    with Image.open(d / "sheet.png") as sheet:
        widest_row = max(sum(panels[k].width for k in row) for row in SHEET_PANELS)
        assert sheet.width > widest_row * SHEET_DPI / DPI


def test_log_axis_labels_are_plain_unicode():
    """Log-axis labels: powers of ten as 10 with superscripts; 2 and 5 x
    10^k only where the axis spans less than two decades; no mathtext."""
    from analysis.figures import new_figure, set_log
    fig = new_figure()
    ax = fig.add_subplot()
    ax.plot([0.02, 0.09], [1e-3, 1e2])
    set_log(ax, "xy")
    ax.set_xlim(0.015, 0.095)
    ax.set_ylim(1e-3, 1e2)
    major, minor = ax.yaxis.get_major_formatter(), ax.yaxis.get_minor_formatter()
    assert major(1e-3) == "10\u207b\u00b3" and major(100.0) == "10\u00b2" and major(1.0) == "10\u2070"
    assert minor(2e-3) == ""                                    # five decades: no minor label
    assert ax.xaxis.get_minor_formatter()(5e-2) == "5\u00d710\u207b\u00b2"    # under one decade
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.get_xticklabels() + ax.get_yticklabels()
              + ax.get_xticklabels(minor=True) + ax.get_yticklabels(minor=True)]
    assert labels and not any("$" in text for text in labels)


def test_sheet_panels_end_where_their_neighbours_begin(tmp_path):
    """A panel's crop holds its own axes and margins, never a neighbour's
    axes or its right margin (the 2 x 2 angle figure)."""
    from analysis.figures import PANEL_MARGINS, _angles_figure, _panels, fixed_layout
    from analysis.pipeline import RunAnalysis
    d = tmp_path / "run"
    write_tiny_run(d)
    catalog = RunAnalysis(d).load().catalog().results.catalog
    fig = _angles_figure(catalog)
    fixed_layout(fig, rows=2, cols=2)
    fig.canvas.draw()
    panels = {}
    _panels(fig, "angles", fig.axes, panels)
    left, right, bottom, top = (round(m * fig.dpi) for m in PANEL_MARGINS)
    width = fig.canvas.get_renderer().width
    upper_left, upper_right = fig.axes[0].bbox, fig.axes[1].bbox
    assert upper_right.x0 - left < upper_left.x1 + right    # margins overlap: the case of the rule
    # the right panel starts after the left axes' right margin, the left one
    # ends before the right axes' frame
    assert panels[("angles", 1)].width <= width - (upper_left.x1 + right) + 1
    assert panels[("angles", 0)].width <= upper_right.x0 - (upper_left.x0 - left)
    # each still holds its axes and its full margins elsewhere
    assert panels[("angles", 0)].width >= upper_left.width + left + right
    assert panels[("angles", 0)].height >= upper_left.height + top + bottom
