"""The same scene gives the same bytes on every machine (issue 19).

The functions of workflow/reproducible.py against the library ones they
replace, on values whose answer is known; the generation path free of
BLAS and libm calls; and the generated files of every example scene, of
an ensemble member and of a scene aimed by direction and angle, one
digest under every BLAS kernel, numpy CPU-feature setting and glibc
libm variant this machine can select.
"""
import ast
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from workflow import reproducible as exact

from conftest import REPO


def ulps(got, want):
    got, want = np.asarray(got, float), np.asarray(want, float)
    return float(np.max(np.abs(got - want) / np.spacing(np.abs(want))))


def test_sums_are_exact():
    # 1e16 + 1 - 1e16 is 1, where a left-to-right or pairwise sum gives 0
    assert exact.total([1e16, 1.0, -1e16]) == 1.0
    v = np.array([[1e16, 0.0, 1.0], [1.0, 3.0, 0.0], [-1e16, 0.0, 0.0]])
    assert exact.weighted_sum([1.0, 1.0, 1.0], v).tolist() == [1.0, 3.0, 1.0]
    assert exact.dot([3.0, 4.0], [3.0, 4.0]) == 25.0 and exact.norm([3.0, 4.0]) == 5.0
    assert exact.matvec(np.eye(3), [1.0, 2.0, 3.0]).tolist() == [1.0, 2.0, 3.0]
    p = np.arange(12.0).reshape(4, 3)
    m = np.arange(9.0).reshape(3, 3)
    assert np.array_equal(exact.points_times(p, m), p @ m)    # integers: exact
    assert np.array_equal(exact.matmul(m, m), m @ m)


def test_powers_logs_and_exponentials_within_a_few_ulps():
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(1e-300, 1e3, 20000), rng.uniform(0.5, 2.0, 20000)])
    assert ulps(exact.log(x), np.log(x)) <= 4
    y = np.concatenate([rng.uniform(-1 + 1e-12, 5.0, 20000), rng.uniform(-1e-9, 1e-9, 2000)])
    assert ulps(exact.log1p(y), np.log1p(y)) <= 4
    z = rng.uniform(-700, 700, 20000)
    assert ulps(exact.exp(z), np.exp(z)) <= 2
    p = rng.uniform(1e-3, 1.0, 2000)
    assert ulps(exact.power(p, 1 / 7.3), p ** (1 / 7.3)) <= 4
    assert ulps(exact.cbrt(p), np.cbrt(p)) <= 4
    assert exact.power(3.0, 2) == 9.0 and exact.power(2.0, -2) == 0.25
    assert exact.log(1.0) == 0.0 and exact.exp(0.0) == 1.0
    assert exact.log(2.0) == math.log(2.0) and exact.log(8.0) == 3 * math.log(2.0)


def test_angles_in_degrees():
    assert exact.cos_sin_deg(0.0) == (1.0, 0.0)
    assert exact.cos_sin_deg(90.0) == (0.0, 1.0)           # exact, no 6e-17
    assert exact.cos_sin_deg(-90.0) == (0.0, -1.0)
    assert exact.cos_sin_deg(180.0) == (-1.0, 0.0)
    assert exact.cos_sin_deg(450.0) == (0.0, 1.0)
    c, s = exact.cos_sin_deg(45.0)
    assert abs(c - math.sqrt(0.5)) <= 1.2e-16 and abs(s - math.sqrt(0.5)) <= 1.2e-16
    d = np.random.default_rng(1).uniform(-720, 720, 20000)
    c, s = exact.cos_sin_deg(d)
    assert np.max(np.abs(c - np.cos(np.radians(d)))) < 4e-15
    assert np.max(np.abs(s - np.sin(np.radians(d)))) < 4e-15
    for y, x in [(1.0, 1.0), (1.0, 0.0), (0.0, -1.0), (-1.0, -1.0), (0.3, -2.0), (-5.0, 1e-3)]:
        assert exact.atan2_deg(y, x) == pytest.approx(math.degrees(math.atan2(y, x)), rel=1e-15)
    assert exact.atan2_deg(1.0, 1.0) == 45.0 and exact.asin_deg(1.0) == 90.0
    assert exact.asin_deg(0.5) == pytest.approx(30.0, rel=1e-15)
    r = exact.rotation_matrix_deg((0.0, 0.0, 90.0))
    assert r.tolist() == [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]


def test_standard_normal_has_the_moments_of_one():
    z = exact.standard_normal(np.random.default_rng(3), (200001, 3))
    assert z.shape == (200001, 3)
    assert abs(z.mean()) < 0.01 and abs(z.std() - 1.0) < 0.01
    assert abs(np.mean(z ** 4) - 3.0) < 0.05                 # a normal's kurtosis
    assert np.array_equal(z, exact.standard_normal(np.random.default_rng(3), (200001, 3)))


# calls whose last bit depends on the CPU: BLAS (numpy's @, dot, linalg),
# glibc's FMA variants (math.*, Python's ** on floats) and numpy's
# dispatched transcendental ufuncs
_MACHINE_MATH = {"math": set("sin cos tan exp expm1 log log1p log2 log10 pow atan atan2 asin acos "
                             "sinh cosh tanh radians degrees cbrt".split()),
                 "np": set("sin cos tan exp expm1 log log1p log2 log10 power float_power arctan "
                           "arctan2 arcsin arccos radians degrees deg2rad rad2deg cbrt dot vdot "
                           "inner matmul einsum tensordot linalg".split())}


def _machine_math(path):
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.MatMult):
            found.append((node.lineno, "@"))
        elif isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow) and not all(
                isinstance(side, ast.Constant) and type(side.value) is int
                for side in (node.left, node.right)):
            found.append((node.lineno, "**"))
        elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) \
                and node.attr in _MACHINE_MATH.get(node.value.id, ()):
            found.append((node.lineno, f"{node.value.id}.{node.attr}"))
    return found


def test_the_generation_path_calls_no_machine_dependent_math():
    """Every workflow module that generating a run directory (or an ensemble
    member, or a Q* point) imports uses workflow/reproducible.py instead."""
    code = ("import sys, workflow.rundir, workflow.overrides, workflow.qstar, workflow.sweep.spec;"
            "print('\\n'.join(m.__file__ for k, m in sys.modules.items()"
            " if k.startswith('workflow') and getattr(m, '__file__', None)))")
    files = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                           text=True, check=True).stdout.split()
    from pathlib import Path
    found = {f: _machine_math(Path(f)) for f in files if not f.endswith("reproducible.py")}
    assert len(found) >= 15
    assert not {f: v for f, v in found.items() if v}


_DIGESTS = r"""
import hashlib, json, tomllib
from pathlib import Path
from workflow.rundir import plan
scenes = {p.stem: p for p in sorted(Path("inputs").glob("*.toml"))
          if "bodies" in tomllib.loads(p.read_text())}
member = tomllib.loads(Path("inputs/paper_test_case.toml").read_text())
member["numerics"].update(perturbation=0.01, seed=12345)     # an ensemble member
aimed = tomllib.loads(Path("inputs/sphere_offcentre.toml").read_text())
aimed["impact"]["direction"] = [-0.9, 0.31, -0.17]
aimed["impact"]["offset_angle_deg"] = 33.0
aimed["bodies"]["target"]["orientation"] = [13.0, -27.5, 101.0]
scenes.update(paper_test_case_member=member, aimed_by_direction=aimed)
out = {}
for name, scene in scenes.items():
    files = plan(scene).files
    for k in ("system.data", "settings.in", "derived.json", "derivation.txt"):
        out[f"{name}/{k}"] = hashlib.sha256(files[k].encode()).hexdigest()
print(json.dumps(out))
"""

# every kernel OpenBLAS 0.3 can be told to use on x86-64 (OPENBLAS_CORETYPE),
# numpy's dispatched features off, glibc's FMA/AVX2 libm variants off
MACHINES = {
    "as found": {},
    "OpenBLAS Prescott, numpy baseline only, glibc without FMA": dict(
        OPENBLAS_CORETYPE="Prescott", GLIBC_TUNABLES="glibc.cpu.hwcaps=-AVX2,-FMA,-AVX",
        NPY_DISABLE_CPU_FEATURES="SSSE3 SSE41 POPCNT SSE42 AVX F16C FMA3 AVX2 AVX512F "
                                 "AVX512CD AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL"),
    "OpenBLAS Nehalem": dict(OPENBLAS_CORETYPE="Nehalem"),
    "OpenBLAS Sandybridge, glibc without FMA": dict(
        OPENBLAS_CORETYPE="Sandybridge", GLIBC_TUNABLES="glibc.cpu.hwcaps=-AVX2,-FMA"),
    "OpenBLAS Haswell": dict(OPENBLAS_CORETYPE="Haswell"),
    "OpenBLAS Zen, numpy without AVX2": dict(OPENBLAS_CORETYPE="Zen",
                                             NPY_DISABLE_CPU_FEATURES="AVX2 FMA3"),
}


def _digests(env):
    proc = subprocess.run([sys.executable, "-c", _DIGESTS], cwd=REPO, capture_output=True,
                          text=True, env=dict(os.environ, **env), timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout)


def test_every_example_scene_has_one_digest_on_every_kernel():
    first, *rest = MACHINES.items()
    want = _digests(first[1])
    assert len(want) >= 4 * 8 and "paper_test_case_member/system.data" in want
    for name, env in rest:
        got = _digests(env)
        assert got == want, (name, sorted(k for k in want if got.get(k) != want[k]))
