# Thin front end. Every target installs what is missing first (make deps).
PY      := .venv/bin/python
NP      ?= auto
BUILD   := build
STAMPS  := .stamps

.PHONY: all deps deps-system deps-python build bytecode test test-long test-modern paper bench bench-styles bench-scaling bench-impact bench-accuracy bench-sorting bench-hardcore bench-balance bench-record-cost bench-reproducibility bench-bodies bench-sweep bench-analysis stress reliability clean
all: build

deps: deps-python

deps-system:
	@./tools/deps.sh system

deps-python: deps-system
	@./tools/deps.sh python

# (cmake's own make, without the jobserver of a make -j that called this one)
$(BUILD)/lmp: deps-system $(wildcard lammps_plugin/src/*) lammps_plugin/CMakeLists.txt
	@cmake -S lammps_plugin -B $(BUILD) -DCMAKE_BUILD_TYPE=Release >/dev/null
	@env -u MAKEFLAGS -u MFLAGS cmake --build $(BUILD) -j 2 -- --no-print-directory

# the styles and the Python environment (make -j 2 builds them side by side)
build: $(BUILD)/lmp deps-python

# the suite on both cores (pytest-xdist; 3 workers keep 2 cores busy while
# tests wait on their LAMMPS processes: 160 s against 210 s with 2, issue 19),
# without the tests marked slow;
# make test-long runs everything, the fuzz tests with all their examples
# (before an issue is resolved)
# The styles build while the Python environment installs (a fresh clone:
# 30 s before the suite instead of about 35 s one after the other).
test:
	@$(MAKE) --no-print-directory -j 2 build bytecode
	$(PY) -m pytest -q -n 3 --dist worksteal -m "not slow" tests

test-long:
	@$(MAKE) --no-print-directory -j 2 build bytecode
	FRAGMENT_TEST_LONG=1 $(PY) -m pytest -q -n 3 --dist worksteal tests

# the project's own modules compiled once (1 s), so that the suite's ~40
# Python processes do not each compile them again where
# PYTHONDONTWRITEBYTECODE is set (tools/deps.sh does the same for .venv)
bytecode: deps
	@$(PY) -m compileall -q -j 0 workflow analysis rundir benchmarks tools tests

# the styles as a plugin in a modern LAMMPS (PyPI wheel in .venv-modern,
# tools/deps_modern.sh) against build/lmp: README "On a modern LAMMPS"
test-modern: build
	@./tools/deps_modern.sh
	@cmake -S lammps_plugin -B $(BUILD)/modern -DFRAGMENT_PLUGIN=ON \
		-DLAMMPS_PYTHON=$(CURDIR)/.venv-modern/bin/python >/dev/null
	@cmake --build $(BUILD)/modern -j 2 -- --no-print-directory
	FRAGMENT_REQUIRE_MODERN=1 $(PY) -m pytest -q tests/test_styles_modern.py

# the reference run, then an 8-member ensemble of it (seeded perturbation)
# beside it: results/paper/ensemble/ (comparison.csv, sheet_ensemble.png)
paper: build
	$(PY) -m workflow run inputs/paper_test_case.toml --np $(NP) --out results/paper --force --pictures
	$(PY) -m workflow ensemble inputs/paper_test_case.toml --members 8 --out results/paper/ensemble \
		--force --compare results/paper

bench: bench-styles bench-scaling bench-accuracy bench-sorting bench-hardcore bench-balance bench-reproducibility bench-analysis

bench-styles: build
	$(PY) -m benchmarks styles

# FULL=1: the 1e6-element impact too (benchmarks/impact.py, about half an hour)
bench-scaling: build
	$(PY) -m benchmarks scaling
ifneq ($(FULL),)
	$(PY) -m benchmarks impact
endif

bench-impact: build
	$(PY) -m benchmarks impact

bench-accuracy: build
	$(PY) -m benchmarks accuracy

bench-sorting: build
	$(PY) -m benchmarks sorting

# 1 rank, 2 ranks, 2 ranks balanced on scenes of growing size (--np auto's rule)
bench-balance: build
	$(PY) -m benchmarks balance

# the break record's cost before and after it left the force computation
bench-record-cost: build
	$(PY) -m benchmarks record-cost

# where a run of one data file is bit-identical and where not (docs/reproducibility.md)
bench-reproducibility: build
	$(PY) -m benchmarks reproducibility

# shapes, lattices and strengths (docs/bodies.md; about an hour)
bench-bodies: build
	$(PY) -m benchmarks bodies

# a sweep's coordinator: cost per member, first member of 100,000, busy slots
bench-sweep: build
	$(PY) -m benchmarks sweep

# the analysis of a run by stages, and make paper warm, against an earlier commit
bench-analysis: build
	$(PY) -m benchmarks analysis

# the hard-core limit and the contact methods against it (docs/benchmarks.md)
bench-hardcore: build
	$(PY) -m benchmarks hardcore

# the hostile and new-user cases of tests/reliability as a table (about 6 minutes; the
# same cases are tests/test_reliability.py, marked slow: make test-long)
reliability: build
	$(PY) -m tests.reliability --out docs/reliability.md

stress: build
	$(PY) -m benchmarks stress

clean:
	rm -rf $(BUILD) results .pytest_cache
