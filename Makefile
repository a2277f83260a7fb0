# grasp_mars — every target installs the project into .venv first (once).
PY := .venv/bin/python
STAMP := .venv/.installed
export HF_HUB_OFFLINE := 1
export HF_DATASETS_OFFLINE := 1

.PHONY: install test test-fast test-integration test-slow demo reproduce reproduce-full experiments bench lint assets clean

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || python3.11 -m venv .venv
	$(PY) -m pip install --upgrade --quiet pip
	$(PY) -m pip uninstall --quiet --yes grasp_mars 2>/dev/null || true  # the same code installed under its former name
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

# the goal's comparison at scale: MARS-TD3-BC (3 seeds), the paper's 3-d hand, multistep TD3-BC, the oracle and the heightmap rule, on the pile, packed and the unseen family, protocol and U{1..16} (within 2 h on 2 cores from scratch); flags: make reproduce ARGS="--seeds=[0]"
reproduce: install
	.venv/bin/grasp-mars-reproduce $(ARGS)

# the paper's whole comparison (grasp_mars.experiments.pipeline.FULL_COMPARISON): make reproduce's rows plus MARS's ablations, the single-step baselines, lerobot's ACT, the two studies and the random policies (about 3.3 h; resumable, every stage is cached)
FULL_COMPARISON = --variants=[mars,no_v,no_dynamics,plain_vae,fixed_wrist] --baselines=[td3bc,multistep_td3bc,dense_td3bc,frameskip_td3bc] --lerobot_baselines=[act_successes] --interval_study=[fixed4,fixed8,fixed12,random4,random8,random12] --latent_dims=[2,4,8,16] --oracle_intervals=[fixed8] --random_rows=true
reproduce-full: install
	.venv/bin/grasp-mars-reproduce $(FULL_COMPARISON) $(ARGS)

# the one-seed pipeline changes of results/analysis.md, on the cached stages of `make reproduce`
experiments: install
	$(PY) -m grasp_mars.experiments.experiments_table --run=true $(ARGS)

bench: install
	$(PY) scripts/bench.py

lint: install
	.venv/bin/ruff check grasp_mars lerobot_policy_grasp_mars scripts tests

assets: install
	$(PY) scripts/make_primitives.py

clean:
	rm -rf .venv
