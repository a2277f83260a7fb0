"""Markdown table of the pipeline changes run by scripts/reproduce_experiments.sh.

    python scripts/experiments_table.py [outputs/experiments] [results/summary.json]

One row per changed method of each experiment's summary.json, next to the first seed of the
main run (the same dataset, encoder and MARS)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROWS = {  # experiment -> (methods to show, what changed)
    "grasp_features": (
        ["mars_td3bc_gf", "mars_td3bc_gf_c16"],
        "critic sees the features under the grasp point",
    ),
    "bc_only": (["mars_td3bc"], "alpha = 0 (pure BC)"),
    "alpha10": (["mars_td3bc"], "alpha = 10"),
    "candidates64": (["mars_td3bc_c64"], "64 critic-ranked prior latents"),
}


def fmt(m: dict, k: str) -> str:
    return f"{m[k]['per_seed'][0]:.3f}"


def main() -> None:
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "outputs/experiments")
    main_summary = Path(sys.argv[2] if len(sys.argv) > 2 else "results/summary.json")
    lines = ["| change | method | GSR | DR | MSR | command |", "|---|---|---|---|---|---|"]
    if main_summary.is_file():
        ms = json.loads(main_summary.read_text())["methods"]
        for m in ("mars_td3bc", "mars_td3bc_c16"):
            if m in ms:
                lines.append(
                    f"| none (main run, first seed) | {ms[m]['label']} | {fmt(ms[m], 'gsr')} | "
                    f"{fmt(ms[m], 'dr')} | {fmt(ms[m], 'msr')} | `make reproduce` |"
                )
    for name, (methods, what) in ROWS.items():
        p = root / name / "summary.json"
        if not p.is_file():
            continue
        s = json.loads(p.read_text())
        flags = {
            k: v for k, v in s["config"].items() if k in ("alpha", "candidates", "grasp_features")
        }
        for m in methods:
            if m in s["methods"]:
                r = s["methods"][m]
                lines.append(
                    f"| {what} | {r['label']} | {fmt(r, 'gsr')} | {fmt(r, 'dr')} | "
                    f"{fmt(r, 'msr')} | `scripts/reproduce_experiments.sh` ({name}: {flags}) |"
                )
    print("\n".join(lines))


if __name__ == "__main__":
    main()
