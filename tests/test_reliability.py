# SPDX-License-Identifier: GPL-2.0-or-later
"""The reliability cases (tests/reliability) as tests: each case must end
in a good class (clean error, correct run, marked partial).

About 6 minutes of the two cores for the whole set: marked slow, run by
``make test-long``; ``make reliability`` runs the same cases and writes
the table (docs/reliability.md).

Each case runs in a directory of its own under the worker's temporary
directory; the fixture run directories are built once for all the
workers of a session (under a lock, :mod:`reliability.fixtures`), and
the few cases that must run alone wait for the others
(:data:`reliability.registry.ALONE`, :func:`reliability.runner.turn`).
"""
import os

import pytest

from reliability import all_cases
from reliability.judging import GOOD
from reliability.runner import begin, end, run_case

pytestmark = [pytest.mark.slow, pytest.mark.lammps]

CASES = all_cases()


@pytest.fixture(scope="session")
def reliability_session(tmp_path_factory):
    """Cases under this worker's temporary directory; the fixtures and
    the locks in one directory for the whole session (beside the workers'
    own directories under pytest-xdist)."""
    base = tmp_path_factory.getbasetemp()
    shared = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
    begin(base / "reliability", shared=shared / "reliability-shared")
    yield
    end()


def _row_text(row):
    return (f"{row.kind}/{row.name}: {row.cls}\n"
            f"  command:  {row.command}\n"
            f"  exit:     {row.exit}\n"
            f"  happened: {row.happened}\n"
            f"  note:     {row.note}")


@pytest.mark.parametrize("index, kind, name, fn", CASES,
                         ids=[f"{kind}/{name}" for _, kind, name, _ in CASES])
def test_case(reliability_session, index, kind, name, fn):
    row = run_case(index, kind, name, fn)
    if row.cls == "not run":
        if row.trace:
            pytest.fail(f"{row.happened}\n{row.trace}", pytrace=False)
        pytest.skip(row.happened)
    assert row.cls in GOOD, _row_text(row)
