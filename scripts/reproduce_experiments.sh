#!/usr/bin/env bash
# The pipeline changes tried in results/analysis.md, each on the first training seed, reusing
# the cached dataset, encoder and MARS of `make reproduce` (outputs/reproduce/). Each writes its
# own small report under outputs/experiments/NAME/ (REPORT.md, summary.json).
set -euo pipefail
export HF_HUB_OFFLINE=1
R=".venv/bin/grasp-mars-reproduce --seeds=[0] --variants=[mars] --baselines=[] --rerun=false --candidates=0"
run() { name=$1; shift; [ -f "outputs/experiments/$name/REPORT.md" ] || $R --results_dir="outputs/experiments/$name" "$@"; }
run grasp_features --grasp_features=true --candidates=16   # critic sees the features under the grasp point
run bc_only --alpha=0.0                 # lambda = 0: pure behaviour cloning in the latent space
run alpha10 --alpha=10.0                # 4x the paper's weight on Q
run candidates64 --candidates=64        # more critic-ranked prior latents
.venv/bin/python scripts/experiments_table.py outputs/experiments results/summary.json
