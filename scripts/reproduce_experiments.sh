#!/usr/bin/env bash
# The pipeline changes tried in results/analysis.md, each on the first training seed, reusing
# the cached dataset, encoder and MARS of `make reproduce` (outputs/reproduce/); each writes its
# own small report under outputs/experiments/NAME/ (REPORT.md, summary.json), then the table.
# = `make experiments`; the experiments are listed in grasp_mars/experiments/experiments_table.py.
set -euo pipefail
export HF_HUB_OFFLINE=1
exec .venv/bin/python -m grasp_mars.experiments.experiments_table --run=true "$@"
