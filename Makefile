# grasp_mars — every target installs the project into .venv first (once).
PY := .venv/bin/python
STAMP := .venv/.installed
export HF_HUB_OFFLINE := 1
export HF_DATASETS_OFFLINE := 1

.PHONY: install test test-fast test-integration test-slow demo reproduce experiments bench lint assets clean

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || python3.11 -m venv .venv
	$(PY) -m pip install --upgrade --quiet pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

test: install
	$(PY) -m pytest -q -m "not slow" tests

test-fast: install
	$(PY) -m pytest -q -m "not slow and not integration" tests

test-integration: install
	$(PY) -m pytest -q -m integration tests

test-slow: install
	$(PY) -m pytest -q -m slow tests

demo: install
	.venv/bin/grasp-mars-demo

# the paper's comparison at scale, protocol and random intervals, with the two studies (about 2 h on 2 cores from scratch); flags: make reproduce ARGS="--seeds=[0]"
reproduce: install
	.venv/bin/grasp-mars-reproduce $(ARGS)

# the one-seed pipeline changes of results/analysis.md, on the cached stages of `make reproduce`
experiments: install
	$(PY) -m grasp_mars.experiments.experiments_table --run=true $(ARGS)

bench: install
	$(PY) scripts/bench.py

lint: install
	.venv/bin/ruff check grasp_mars scripts tests

assets: install
	$(PY) scripts/make_primitives.py

clean:
	rm -rf .venv
