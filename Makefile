# Two commands on a fresh machine with python3 (3.10 to 3.13):
#   make demo   the main job (creates .venv with the pinned dependencies first)
#   make test   every test (same set-up)
#   make docs   the generated pages of docs/ (test/test_docs.py fails when one is stale)
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test test-all bench compare floor docs clean

demo: $(STAMP)
	tools/isolated $(PY) -m omp_cli.launch --config config/paper_circle.yaml --config config/paper_experiment.yaml \
		--mode lockstep --record runs/demo-$$(date +%Y%m%d-%H%M%S)

# the test files spread over the cores (each file on one worker: its fixtures computed once)
test: $(STAMP)
	tools/isolated $(PY) -m pytest -n auto --dist loadfile --max-worker-restart 0 -m "not long"

# every test, the long graph runs' other cases too (about 20 minutes on the 2-core machine)
test-all: $(STAMP)
	tools/isolated $(PY) -m pytest -n auto --dist loadfile --max-worker-restart 0

bench: $(STAMP)
	$(PY) bench/bench_core.py
	tools/isolated $(PY) bench/bench_graph.py
	tools/isolated $(PY) bench/bench_bags.py
	tools/isolated $(PY) bench/bench_robustness.py
	$(PY) bench/bench_tracks.py
	$(PY) bench/bench_camera.py
	$(PY) bench/bench_batch.py
	tools/isolated $(PY) bench/bench_compression.py

# the control laws against each other, each with its tuned gains (docs/laws.md)
compare: $(STAMP)
	$(PY) -m omp_cli.compare --config config/paper_circle.yaml --config config/paper_experiment.yaml \
		--config config/tuned_gains.yaml --out runs/compare-$$(date +%Y%m%d-%H%M%S)

# the experiment's camera lap on the calibrated floor, its figures beside the paper's bands
floor: $(STAMP)
	$(PY) -m omp_cli.sim --mode components --config config/paper_circle.yaml \
		--config config/paper_experiment.yaml --config config/camera_features.yaml \
		--config config/paper_floor.yaml --out runs/floor-$$(date +%Y%m%d-%H%M%S)

# the generated parts of docs/: docs/parameters.md (every parameter, from the table) and the
# commands' usage blocks (from their parsers) in README.md and docs/
docs: $(STAMP)
	$(PY) tools/generate_docs.py
	$(PY) tools/usage.py README.md docs/*.md

$(STAMP): requirements.txt requirements-robot.txt requirements-studies.txt setup.py setup.cfg package.xml
	@$(PYTHON) -c 'import sys; v = sys.version_info[:2]; sys.exit(0 if (3, 10) <= v <= (3, 13) else \
		"omp_backstepping needs CPython 3.10 to 3.13 (ROS 2 Jazzy wheels); $(PYTHON) is %d.%d. Try make PYTHON=python3.12" % v)'
	@$(PYTHON) -m venv $(VENV) || { echo "python3 -m venv failed: on Debian/Ubuntu install python3-venv (apt-get install python3-venv)"; exit 1; }
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.txt
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps -e .
	# the robot-only wheels, for the test that installs them into a fresh venv offline
	$(PY) -m pip download --quiet --disable-pip-version-check -d $(VENV)/wheelhouse \
		-r requirements-robot.txt setuptools wheel
	@touch $@

clean:
	rm -rf $(VENV) build install log runs .pytest_cache
