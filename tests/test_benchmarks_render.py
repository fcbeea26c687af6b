"""The benchmarks' renderer: docs/benchmarks.md and the README's numbers are
what the committed records render to, and the marked sections are replaced
without touching the rest."""
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks import render
from benchmarks.common import RECORDS, REPO


def _section(text, name):
    begin, end = render.markers(name)
    return text[text.index(begin):text.index(end)]


def test_docs_and_readme_are_rendered_from_the_records(tmp_path):
    out, readme = tmp_path / "benchmarks.md", tmp_path / "README.md"
    shutil.copy(REPO / "docs" / "benchmarks.md", out)
    shutil.copy(REPO / "README.md", readme)
    done = render.render(RECORDS, out, readme)
    assert set(done) == set(render.load_records(RECORDS)) and {"styles", "stress", "accuracy"} <= set(done)
    committed = (REPO / "docs" / "benchmarks.md").read_text()
    for name, marker in render.SECTIONS.items():     # a section without a record is kept
        if render.markers(marker)[0] not in committed:
            continue
        assert _section(out.read_text(), marker) == _section(committed, marker), \
            f"docs/benchmarks.md section {marker!r} is not its record rendered: python -m benchmarks render"
    assert readme.read_text() == (REPO / "README.md").read_text(), \
        "README.md's numbers are not the records rendered: python -m benchmarks render"
    assert "quick" not in _section(readme.read_text(), render.README_BLOCK)
    assert (tmp_path / "stress.png").exists() and (tmp_path / "accuracy_work_precision.png").exists()
    for name in set(render.TITLES) - set(done):     # the README points to its section
        assert f"**{render.TITLES[name]}**" in _section(readme.read_text(), render.README_BLOCK)


def test_replace_section_keeps_the_rest():
    text = "# T\n\nintro\n\n<!-- a:begin -->\nold\n<!-- a:end -->\n\ntail\n"
    new = render.replace_section(text, "a", "new body\n")
    assert new == "# T\n\nintro\n\n<!-- a:begin -->\nnew body\n<!-- a:end -->\n\ntail\n"
    assert render.replace_section(new, "b", "x").endswith("tail\n\n<!-- b:begin -->\nx\n<!-- b:end -->\n")
    with pytest.raises(ValueError, match="unbalanced markers of section 'a'"):
        render.replace_section("<!-- a:begin -->\nno end\n", "a", "x")


def test_command_line_lists_every_subcommand():
    out = subprocess.run([sys.executable, "-m", "benchmarks", "--help"], cwd=Path(REPO),
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    for name in ("styles", "scaling", "accuracy", "sorting", "stress", "render"):
        assert f"\n    {name} " in out.stdout


def test_probe_reads_cases_as_numerics_overrides():
    from benchmarks.probe import parse_case
    assert parse_case("contact_method=subcycle,contact_overlap=0.00625") == {
        "contact_method": "subcycle", "contact_overlap": 0.00625}
    with pytest.raises(SystemExit, match="is not key=value"):
        parse_case("contact_overlap")
