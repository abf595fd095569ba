# Entry points. Every target creates the virtual environment when it is missing, by the README's
# documented install (the project with its `test` extra, pinned by requirements/stack.txt as a
# constraints file, then escnn without its Fortran-only dependency py3nj), so every fresh-clone
# run proves that path.
#   make demo    the main job: synthetic data, train EMLP + baselines, evaluate, report
#   make verify  the whole test suite (unit tests + equivariance property suites + browser test)
#   make bench   pytest-benchmark suites (speed ratios, side by side)
#   make report  render reports/index.html from the latest results JSON
#   make faults  the fault suite, thorough: two writers, kill -9, a full disk, flipped bits, bad pixels
#   make real    REAL=<folder in Ge et al.'s layout>: the real-photo protocol (eqhand real): pre-train on the
#                realcrops world, fine-tune EMLP, MLP and GNN on the 500 photos' joints, evaluate fixed, rotated
#                and at every 45 degrees, write reports/real/ (Table 2 in joints, picture grids); resumable
#   make mutants every equivariance mutant of every stage (and inside the encoder's residual blocks)
#                against the property suites, float32 and float64 (eqcheck mutate; score + survivors
#                printed, reports/mutants.json, resumable)
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.stack-installed
export PIP_DISABLE_PIP_VERSION_CHECK := 1
export PYTHONHASHSEED := 0

.PHONY: setup verify test properties demo bench report clean fuzz mutants faults real

$(STAMP): requirements/stack.txt pyproject.toml packages/eqcheck/pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q -c requirements/stack.txt -e ./packages/eqcheck -e ".[test]" 2>&1 | grep -v "is ignored: it is neither" || true
	$(BIN)/python -m pip install -q --no-deps escnn==1.0.11 2>&1 | grep -v "is ignored: it is neither" || true
	$(BIN)/python -W ignore::UserWarning -c "import torch, escnn, emlp, eqcheck, eqhand; print('stack ok: torch', torch.__version__)"
	@touch $(STAMP)

setup: $(STAMP)

# Two sessions: the suite (its plugin writes reports/results.json and reports/index.html at the
# end), then the browser tests, which open the report just written in headless Chromium. The time
# of each phase (set-up, chromium, unit tests, browser tests) is printed at the end (scripts/timed-phases.sh),
# and the 15 slowest tests after the suite (to keep the budget in view).
verify:
	@bash scripts/timed-phases.sh "set-up" $(MAKE) --no-print-directory setup -- \
	  "chromium" bash scripts/ensure-chromium.sh -- \
	  "unit tests" $(BIN)/python -m pytest -p no:cacheprovider -m "not slow and not browser" --durations=15 -- \
	  "browser tests" env EQCHECK_REPORT_REQUIRED=1 $(BIN)/python -m pytest -p no:cacheprovider -m browser \
	    --eqcheck-no-report tests/eqcheck/report tests/eqhand/apps/test_real_browser.py

test: setup
	$(BIN)/python -m pytest tests

properties: setup
	$(BIN)/python -m pytest -m equivariance properties

demo: setup
	$(BIN)/python -m eqhand.apps.demo

# The loaders' fuzz tests at the thorough profile (make verify runs them at the fast one).
fuzz: setup
	EQHAND_FUZZ=thorough $(BIN)/python -m pytest -p no:cacheprovider --eqcheck-no-report tests/fuzz

# The fault suite at its thorough form (several random kill points and flipped bits per case; make
# verify runs its fast form): two writers, kill -9 then the same command, a full 2 MB tmpfs (root),
# flipped bits in every file kind, non-finite images. FAULTS_TABLE=FILE also writes the case table.
faults: setup
	EQHAND_FAULTS=thorough EQHAND_FAULTS_TABLE=$(FAULTS_TABLE) $(BIN)/python -m pytest -p no:cacheprovider --eqcheck-no-report tests/faults

# One run, one record: reports/bench.json + reports/bench.md (docs/PERFORMANCE.md); the ratio
# assertions live in benchmarks/ (never collected by verify). Threads: EQHAND_BENCH_THREADS (default 1).
bench: setup
	$(BIN)/python -m pytest benchmarks --benchmark-enable --benchmark-columns=min,mean,median,rounds -p no:cacheprovider --eqcheck-no-report

# MUTANTS_FLAGS=--fresh starts over instead of resuming reports/mutants.json. The negative controls
# are left out: they check the checks on modules broken on purpose, so a kill must come from a test
# of the model itself (and their fixed float32 constants do not run under --eqcheck-dtype float64).
mutants: setup
	$(BIN)/eqcheck mutate --jobs 2 --dtype float32 --dtype float64 $(MUTANTS_FLAGS) \
	  --target 'Encoder=encoder@properties/test_encoder.py' \
	  --target 'ResidualBlock:body.2=encoder block@properties/test_encoder.py' \
	  --target 'VectorMap=vector map@properties/test_vector_map.py' \
	  --target 'Projection3D=projection@properties/test_projection.py' \
	  --target 'Decoder=decoder@properties/test_decoder.py' \
	  --target 'CameraFrame=frame@properties/test_frame.py' \
	  -- properties -k 'not negative_control'

# REAL_FLAGS: more options of `eqhand real` (e.g. --models emlp, --runs DIR, --out DIR); RUNS / OUT of a
# finished part are kept, so an interrupted `make real` continues where it stopped.
real: setup
	@test -n "$(REAL)" || { echo "make real: give REAL=<folder in Ge et al.'s layout (params.mat, pose_gt.mat, images/)>"; exit 2; }
	$(BIN)/python -m eqhand.apps.real --data "$(REAL)" $(REAL_FLAGS)

report: setup
	$(BIN)/eqcheck report --results reports/results.json --out reports/

clean:
	rm -rf $(VENV) build src/*.egg-info .pytest_cache
