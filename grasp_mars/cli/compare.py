"""``grasp-mars-compare``: GSR, DR and MSR of several evaluations side by side.

    grasp-mars-compare outputs/eval/oracle outputs/eval/mars_td3bc outputs/eval/td3bc \\
        --output_dir=outputs/compare

Each argument is an evaluation folder (``eval_info.json``). Prints and writes
``comparison.md`` and ``comparison.json``, and ``comparison.png``: a bar chart of the three
metrics per evaluation with the per-round spread (standard deviation over rounds) as error
bars. ``--output_dir`` must not exist or be empty.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from grasp_mars.cli.common import markdown_table, prepare_output_dir, write_json

METRICS = ("gsr", "dr", "msr")


def load_eval(path: str | Path) -> dict:
    p = Path(path) / "eval_info.json"
    if not p.is_file():
        raise ValueError(f"{path} is not an evaluation folder (no eval_info.json)")
    info = json.loads(p.read_text())
    cfg = info["config"]["policy"]
    name = Path(cfg["path"]).name if cfg.get("path") else cfg["type"]
    per = info["per_round"]
    row = {"name": name, "dir": str(Path(path)), "rounds": len(per)}
    for m in METRICS:
        vals = np.array([r[m] for r in per], dtype=float)
        row[m] = float(info["aggregated"][m])
        row[f"{m}_round_std"] = float(vals.std()) if len(vals) else 0.0
    row["mean_jerk_m_s3"] = info["aggregated"].get("mean_jerk_m_s3")
    row["time_per_object_s"] = info["aggregated"].get("time_per_object_s")
    return row


def compare(dirs: list[str], output_dir: str) -> dict:
    if not dirs:
        raise ValueError("give at least one evaluation folder")
    rows = [load_eval(d) for d in dirs]
    names = [r["name"] for r in rows]
    if len(set(names)) != len(names):  # disambiguate by folder (and its parent if needed)
        depth = 1 if len({Path(r["dir"]).name for r in rows}) == len(rows) else 2
        for r in rows:
            where = "/".join(Path(r["dir"]).resolve().parts[-depth:])
            r["name"] = f"{r['name']} ({where})"
    out = prepare_output_dir(output_dir)
    table = markdown_table(
        ["policy", "rounds", "GSR", "DR", "MSR", "jerk (m/s^3)", "s per object"],
        [
            [
                r["name"],
                r["rounds"],
                *(f"{r[m]:.3f} ± {r[f'{m}_round_std']:.3f}" for m in METRICS),
                f"{r['mean_jerk_m_s3']:.1f}" if r["mean_jerk_m_s3"] is not None else "-",
                f"{r['time_per_object_s']:.1f}" if r["time_per_object_s"] else "-",
            ]
            for r in rows
        ],
    )
    (out / "comparison.md").write_text(table)
    write_json(out / "comparison.json", {"rows": rows})
    _plot(rows, out / "comparison.png")
    print(table, end="")
    print(f"wrote {out / 'comparison.md'} and {out / 'comparison.png'} (± = std over rounds)")
    return {"rows": rows}


def _plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.arange(len(METRICS))
    w = 0.8 / len(rows)
    fig, ax = plt.subplots(figsize=(max(6, 1.2 * len(rows) + 3), 4))
    for k, r in enumerate(rows):
        ax.bar(
            x + (k - (len(rows) - 1) / 2) * w,
            [r[m] for m in METRICS],
            w,
            yerr=[r[f"{m}_round_std"] for m in METRICS],
            capsize=3,
            label=r["name"],
        )
    ax.set_xticks(x, [m.upper() for m in METRICS])
    ax.set_ylim(0, 1.1)
    ax.set_ylabel("rate (error bar: std over rounds)")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="grasp-mars-compare", description="Compare grasp-mars-eval results (GSR, DR, MSR)."
    )
    ap.add_argument("eval_dirs", nargs="+", help="evaluation folders, each with eval_info.json")
    ap.add_argument(
        "--output_dir",
        default="outputs/compare",
        help="folder for comparison.md/.json/.png; must not exist or be empty "
        "(default: outputs/compare)",
    )
    try:
        args = ap.parse_args(argv)
    except SystemExit as e:  # --help, or argparse's own one-line error
        return int(e.code or 0)
    try:
        compare(args.eval_dirs, args.output_dir)
    except (ValueError, FileExistsError, KeyError) as e:
        print(f"grasp-mars-compare: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
