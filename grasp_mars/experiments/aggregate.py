"""The report's numbers: per-seed results of the folders ``grasp-mars-reproduce`` wrote,
aggregated over training seeds, and the goal check.

Reads evaluation folders (``eval_info.json``), MARS analyses (``mars_analysis.json``), training
logs (``train_log.jsonl``) and the dataset's ``generate_stats.json``; draws nothing (that is
:mod:`grasp_mars.experiments.figures`) and writes no markdown (:mod:`~.report`).
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import shutil
from pathlib import Path

import numpy as np

METRICS = ("gsr", "dr", "msr")
LABELS = {
    "mars_td3bc": "MARS-TD3-BC",
    "mars_td3bc_no_v": "MARS-TD3-BC, no v (ablation)",
    "mars_td3bc_no_dynamics": "MARS-TD3-BC, no dynamics (ablation)",
    "mars_td3bc_plain_vae": "MARS-TD3-BC, plain c-VAE (ablation)",
    "mars_td3bc_gf": "MARS-TD3-BC, grasp-feature critic (ours)",
    "td3bc": "TD3-BC (vanilla)",
    "multistep_td3bc": "Multistep TD3-BC",
    "dense_td3bc": "Dense-observation TD3-BC",
    "frameskip_td3bc": "Frameskip TD3-BC",
    "oracle": "oracle (privileged, ceiling)",
    "random": "random depth pick (floor; recorded the data)",
}
BASELINE_METHODS = ("td3bc", "multistep_td3bc", "dense_td3bc", "frameskip_td3bc")
ABLATION_METHODS = ("mars_td3bc_no_v", "mars_td3bc_no_dynamics", "mars_td3bc_plain_vae")
"""MARS-TD3-BC on the ablated latent spaces: baselines of the goal check, not goal rows."""
PRETRAINED_LIMIT_MB = 20.0
"""``results/pretrained/`` is committed: a larger copy is skipped, not written."""


def label(method: str) -> str:
    if method in LABELS:
        return LABELS[method]
    base, _, k = method.rpartition("_c")
    if base in ("mars_td3bc", "mars_td3bc_gf") and k.isdigit():
        return f"{label(base)} + {k} critic-ranked latents"
    return method


def mean_std(values: list[float]) -> dict:
    """Mean and sample std (ddof 1; 0 for a single value) of per-seed values."""
    a = np.asarray(values, dtype=float)
    return {
        "mean": float(a.mean()),
        "std": float(a.std(ddof=1)) if len(a) > 1 else 0.0,
        "per_seed": [float(x) for x in a],
    }


def aggregate_methods(evals: list[dict]) -> dict[str, dict]:
    """``evals``: rows with method, seed, eval (folder) -> per method, mean / std over seeds."""
    by: dict[str, list[dict]] = {}
    for e in evals:
        info = json.loads((Path(e["eval"]) / "eval_info.json").read_text())
        by.setdefault(e["method"], []).append(e | {"agg": info["aggregated"]})
    out = {}
    for method, rows in by.items():
        res = {"label": label(method), "seeds": [r["seed"] for r in rows]}
        for m in METRICS:
            res[m] = mean_std([r["agg"][m] for r in rows])
        jerk = [r["agg"].get("mean_jerk_m_s3") for r in rows]
        res["mean_jerk_m_s3"] = mean_std([j for j in jerk if j is not None]) if any(jerk) else None
        tpo = [r["agg"].get("time_per_object_s") for r in rows]
        tpo = [t for t in tpo if t]
        res["time_per_object_s"] = mean_std(tpo) if tpo else None
        res["rounds"] = int(rows[0]["agg"]["rounds"])
        res["eval_s"] = float(sum(r["agg"].get("eval_s", 0.0) for r in rows))
        res["eval_dirs"] = [r["eval"] for r in rows]
        res["policy_dirs"] = [r["dir"] for r in rows if r["dir"]]
        out[method] = res
    return out


def goal_check(
    methods: dict[str, dict], goal: float = 0.90, margin: float = 0.10, method: str = "mars_td3bc"
) -> dict:
    """``method`` (MARS-TD3-BC) against the issue's goal: each metric >= goal and >= margin
    ahead of every baseline (the TD3-BC baselines and the MARS ablations)."""
    if method not in methods:
        return {}
    mars = methods[method]
    others = [k for k in methods if k in BASELINE_METHODS or k in ABLATION_METHODS]
    res = {}
    for m in METRICS:
        best = max(others, key=lambda k: methods[k][m]["mean"]) if others else None
        best_v = methods[best][m]["mean"] if best else float("nan")
        v = mars[m]["mean"]
        res[m] = {
            "value": v,
            "goal": goal,
            "reaches_goal": bool(v >= goal),
            "short_of_goal": float(max(0.0, goal - v)),
            "best_baseline": best,
            "best_baseline_value": best_v,
            "lead": float(v - best_v),
            "leads_by_margin": bool(v - best_v >= margin),
        }
    res["met"] = all(res[m]["reaches_goal"] and res[m]["leads_by_margin"] for m in METRICS)
    return res


def goal_checks(methods: dict[str, dict]) -> dict[str, dict]:
    """:func:`goal_check` of every MARS-TD3-BC row that is not an ablation (with critic-ranked
    latents, with the grasp-feature critic)."""
    return {
        m: goal_check(methods, method=m)
        for m in methods
        if m.startswith("mars_td3bc") and m not in ABLATION_METHODS
    }


def aggregate_mars(mars_runs: list[dict]) -> dict[str, dict]:
    """``mars_runs``: rows with variant, seed, dir, analysis (folders) -> per MARS variant, the
    held-out reconstruction error and latent smoothness, mean / std over seeds."""
    out = {}
    for v in dict.fromkeys(r["variant"] for r in mars_runs):
        rows = [r for r in mars_runs if r["variant"] == v]
        an = [json.loads((Path(r["analysis"]) / "mars_analysis.json").read_text()) for r in rows]
        out[v] = {
            "recon_error_cm": mean_std([a["recon_error_cm"] for a in an]),
            "latent_delta_spearman": mean_std([a["latent_delta_spearman"] for a in an]),
            "mars_dirs": [r["dir"] for r in rows],
            "analysis_dirs": [r["analysis"] for r in rows],
        }
    return out


def first_seed_diagnostics(
    evals: list[dict], first_seed: int, encoded: str | Path
) -> tuple[dict[str, dict], dict[str, str]]:
    """:func:`~grasp_mars.evaluation.diagnostics.policy_diagnostics` of the first seed's
    interaction-level policies (MARS-TD3-BC rows and multistep TD3-BC), and the reasons of
    those that could not be diagnosed (e.g. a diverged critic's NaN values: no ranking to give),
    which the report lists instead of stopping."""
    from grasp_mars.evaluation.diagnostics import policy_diagnostics

    diagnostics: dict[str, dict] = {}
    skipped: dict[str, str] = {}
    for e in evals:
        m = e["method"]
        interaction_level = (m in LABELS and m.startswith("mars_td3bc")) or m == "multistep_td3bc"
        if e["seed"] == first_seed and e["dir"] and interaction_level:
            try:
                diagnostics[m] = policy_diagnostics(e["dir"], encoded)
            except ValueError as err:
                skipped[m] = str(err)
                print(f"diagnostics of {m} skipped: {err}")
    return diagnostics, skipped


def dataset_stats(data_dir: str | Path) -> dict:
    """The dataset's size and its recording policy's GSR, from ``generate_stats.json``."""
    gen = json.loads((Path(data_dir) / "generate_stats.json").read_text())["stats"]
    return {
        "rounds": gen["rounds"],
        "frames": gen["frames"],
        "attempts": gen["attempts"],
        "successes": gen["successes"],
        "gsr": gen["gsr"],
        "mb": gen["bytes"] / 1e6,
        "generate_wall_s": gen["wall_s_this_run"],
    }


def train_log(folder: str | Path) -> list[dict]:
    """The rows of a training folder's ``train_log.jsonl`` (none when it has no log)."""
    p = Path(folder) / "train_log.jsonl"
    if not p.is_file():
        return []
    return [json.loads(x) for x in p.read_text().splitlines() if x.strip()]


def hardware() -> dict:
    cpu = platform.processor() or ""
    with contextlib.suppress(OSError):  # not Linux: keep platform.processor()
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    mem_gb = None
    with contextlib.suppress(OSError):
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                mem_gb = round(int(line.split()[1]) / 1024**2, 1)
    return {
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "memory_gb": mem_gb,
        "platform": platform.platform(),
        "gpu": "none (CPU only)",
    }


def dir_mb(p: Path) -> float:
    return sum(f.stat().st_size for f in p.rglob("*") if f.is_file()) / 1e6


def copy_pretrained(src: Path, dst: Path) -> None:
    """Copy a pretrained folder without its training checkpoints and logs."""
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(
        src,
        dst,
        ignore=shutil.ignore_patterns(
            "checkpoints", "train_log.jsonl", "loss.png", "train_summary.json"
        ),
    )


def write_pretrained(results_dir: Path, enc_dir: Path, policy_dir: Path) -> dict:
    """``results_dir/pretrained/``: the encoder, MARS and MARS-TD3-BC of ``policy_dir`` (its
    ``mars/`` inside), if together at most :data:`PRETRAINED_LIMIT_MB`. Built in a staging
    folder, so an existing copy is replaced only by a complete one. Returns MB per model, or
    ``{"skipped": why}``."""
    pre = results_dir / "pretrained"
    staging = results_dir / "pretrained.tmp"
    if staging.exists():
        shutil.rmtree(staging)
    copy_pretrained(enc_dir, staging / "encoder")
    copy_pretrained(policy_dir / "mars", staging / "mars")
    copy_pretrained(policy_dir, staging / "mars_td3bc")
    total = dir_mb(staging)
    if total > PRETRAINED_LIMIT_MB:
        shutil.rmtree(staging)
        return {"skipped": f"{total:.1f} MB > {PRETRAINED_LIMIT_MB} MB"}
    if pre.exists():
        shutil.rmtree(pre)
    staging.rename(pre)
    return {k: round(dir_mb(pre / k), 2) for k in ("encoder", "mars", "mars_td3bc")}
