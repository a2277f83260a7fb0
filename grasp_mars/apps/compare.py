"""``grasp-mars-compare``: GSR, DR and MSR of several evaluations side by side.

    grasp-mars-compare --eval_dirs=[outputs/eval/oracle,outputs/eval/mars_td3bc] \\
        --labels=[oracle,MARS-TD3-BC] --output_dir=outputs/compare

Each folder is an evaluation (``eval_info.json``); a row is labelled by ``--labels`` or else by
the evaluated policy's type. Prints and writes ``comparison.md`` and ``comparison.json``, and
``comparison.png``: a bar chart of the three metrics per evaluation with the per-round spread
(standard deviation over rounds) as error bars. ``--output_dir`` must not exist or be empty.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from grasp_mars.io import UserError, markdown_table, prepare_output_dir, write_json

METRICS = ("gsr", "dr", "msr")


@dataclass
class CompareConfig:
    """Compare grasp-mars-eval results (GSR, DR, MSR) side by side."""

    eval_dirs: list[str] = field(default_factory=list)
    """Evaluation folders, each with eval_info.json, e.g.
    --eval_dirs=[outputs/eval/a,outputs/eval/b]."""
    labels: list[str] = field(default_factory=list)
    """A row label per folder, in order ([] = the evaluated policy's type, with the folder
    where two are alike)."""
    output_dir: str = "outputs/compare"
    """Folder for comparison.md/.json/.png; must not exist or be empty."""


def _get(obj, key: str, where: str, path: Path, kind: type | tuple[type, ...] = dict):
    """``obj[key]``, an instance of ``kind``, or a one-line ValueError naming the file and the
    key (``where``: the keys above it, dotted): a hand-edited or truncated eval_info.json
    should say what is missing, not raise a bare KeyError or TypeError."""
    if not isinstance(obj, dict) or key not in obj:
        raise ValueError(
            f"{path}: no key {where}{key} (is it an eval_info.json of grasp-mars-eval?)"
        )
    value = obj[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
        expected = " or ".join(k.__name__ for k in kinds)
        raise ValueError(f"{path}: key {where}{key} is {value!r}, expected {expected}")
    return value


NUMBER = (int, float)


def load_eval(path: str | Path) -> dict:
    p = Path(path) / "eval_info.json"
    if not p.is_file():
        raise ValueError(f"{path} is not an evaluation folder (no eval_info.json)")
    try:
        info = json.loads(p.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{p} is not valid JSON ({e})") from None
    cfg = _get(_get(info, "config", "", p), "policy", "config.", p)
    evaluated = info.get("policy") if isinstance(info.get("policy"), dict) else {}
    if isinstance(evaluated.get("type"), str):  # what was evaluated (recorded since issue 24)
        name = evaluated["type"]
    elif cfg.get("path"):
        name = Path(str(cfg["path"])).name
    else:
        name = _get(cfg, "type", "config.policy.", p, str)
    per = _get(info, "per_round", "", p, list)
    if not per:
        raise ValueError(f"{p}: per_round is empty (an evaluation of no rounds)")
    agg = _get(info, "aggregated", "", p)
    row = {"name": name, "dir": str(Path(path)), "rounds": len(per)}
    for m in METRICS:
        vals = [_rate(_get(r, m, f"per_round[{i}].", p, NUMBER), f"per_round[{i}].{m}", p)
                for i, r in enumerate(per)]  # fmt: skip
        row[m] = _rate(_get(agg, m, "aggregated.", p, NUMBER), f"aggregated.{m}", p)
        row[f"{m}_round_std"] = float(np.std(vals))
    for key in ("mean_jerk_m_s3", "time_per_object_s"):  # optional (older evaluations)
        value = _get(agg, key, "aggregated.", p, NUMBER) if agg.get(key) is not None else None
        if value is not None and not math.isfinite(value):
            raise ValueError(f"{p}: key aggregated.{key} is {value!r}, expected a finite number")
        row[key] = value
    return row


def _rate(value: float, key: str, path: Path) -> float:
    """A metric in [0, 1], or a one-line ValueError naming the file and the key."""
    if not (math.isfinite(value) and 0.0 <= value <= 1.0):
        raise ValueError(f"{path}: key {key} is {value!r}, expected a rate in [0, 1]")
    return float(value)


def compare(dirs: list[str], output_dir: str, labels: list[str] | None = None) -> dict:
    if not dirs:
        raise UserError("give at least one evaluation folder (--eval_dirs=[DIR,...])")
    if labels and len(labels) != len(dirs):
        raise UserError(f"--labels has {len(labels)} labels for {len(dirs)} evaluation folders")
    rows = [load_eval(d) for d in dirs]
    for r, label in zip(rows, labels or (), strict=False):
        r["name"] = label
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
