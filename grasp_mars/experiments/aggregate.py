"""The report's numbers: per-seed results of the folders ``grasp-mars-reproduce`` wrote,
aggregated over training seeds, the goal check and the held-out gates.

Reads evaluation folders (``eval_info.json``), MARS analyses (``mars_analysis.json``), training
logs (``train_log.jsonl``) and the dataset's ``generate_stats.json``; draws nothing (that is
:mod:`grasp_mars.experiments.figures`) and writes no markdown (:mod:`~.report`).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import platform
import re
import shutil
from pathlib import Path

import numpy as np

from grasp_mars.experiments.methods import (
    AT,
    COMPARISON,
    HEADLINE,
    LEROBOT_TRAINED,
    METHODS,
    PACKED,
    PROTOCOL,
    SINGLE_STEP,
    SPLITS,
    UNSEEN,
    at,
    base,
    diagnosed_candidates,
    in_group,
    interval_of,
    interval_parts,
    interval_words,
    split_of,
    split_row,
)
from grasp_mars.io import read_json_dict

METRICS = ("gsr", "dr", "msr")
CRITIC_NAMES = {"grasp_map": "grasp-map critic", "mlp": "MLP critic"}
COMPARISON_METHODS = in_group(COMPARISON)
"""What the headline must lead by MARGIN on GSR and DR: methods that differ from it in the
action representation or in how it is learned. Not the paper-faithful and actor-alone rows:
those are the headline's own method without the changes, reported in "what each change
buys"."""
SINGLE_STEP_METHODS = in_group(SINGLE_STEP)
"""The single-step baselines the headline's MSR must lead by MARGIN."""
CHANGE_METHODS = ("mars_td3bc_paper", "mars_td3bc_actor", "mars_td3bc", "random_data", "random")
"""Rows of "what each change buys" in its order: the paper's configuration, then each change
added (the rows of group CHANGE)."""
GOAL_PILE = 0.90
"""GSR and DR the headline must reach on the pile."""
GOAL_PACKED = 0.85
"""GSR the headline must reach on the packed layout."""
MSR_TOLERANCE = 0.03
"""The headline's MSR must be at least the oracle's minus this (one-sided: above is fine)."""
MARGIN = 0.10
"""Lead the headline must have over the comparison set (GSR, DR) and single-step MSR."""
GATES = (
    ("grasp_value_auc", "grasp-value AUC (the value map at the executed grasps)", 0.85),
    ("grasp_value_auc_near_object", "near-object grasp-value AUC", 0.80),
    ("critic_auc", "critic AUC", 0.85),
    ("critic_auc_near_object", "near-object AUC", 0.80),
    ("policy_within_1_5cm", "policy grasp points within 1.5 cm", 0.90),
    ("candidates_within_1_5cm", "candidates within 1.5 cm", 0.90),
    ("candidate_ranking_auc", "candidate ranking AUC", 0.85),
)
"""The grasp issue's held-out gates: (key of diagnostics' ``gates``, name, lowest value met).
The candidates' two are the policy's two ("the same two for the candidates")."""
PRETRAINED_LIMIT_MB = 20.0
"""``results/pretrained/`` is committed: a larger copy is skipped, not written."""


LATENT_ROW = re.compile(r"mars_td3bc_z(\d+)$")
"""The latent-dimension study's rows (``grasp_mars.experiments.pipeline.LATENT_ROW``)."""
RANDOM = "random16"
"""The random-interval condition of the intermittent goal: U{1..16}."""
GOAL_RANDOM = 0.80
"""GSR and DR the headline must reach under U{1..16} on the pile."""
GOAL_ORACLE = 0.90
"""DR the phase-aware oracle must reach under U{1..16} and every 8 waypoints (the ceiling that
shows the cell is solvable at those intervals)."""
GOAL_FIXED = 0.88
"""GSR the headline must keep under the fixed protocol on the pile (no regression)."""
ORDERING = (
    "mars_td3bc_actor", "multistep_td3bc", "td3bc", "dense_td3bc", "frameskip_td3bc",
    "mars_td3bc_no_v", "mars_td3bc_no_dynamics", "mars_td3bc_plain_vae",
    "act_all", "act_successes", "diffusion_successes", "act_successes_heightmap",
)  # fmt: skip
"""The rows the headline is compared with under random intervals (the paper's ordering)."""


def _g(x: float) -> str:
    return f"{x:g}"


def _recorder(config: dict) -> str:
    """The recording policy in a few words, from the reproduce config's pick fields."""
    pick = config.get("pick", "depth")
    jitter = float(config.get("pick_jitter_m", 0.0)) * 100
    jit = f", {_g(jitter)} cm jitter" if jitter else ""
    if pick == "mix":
        return f"random mixed pick, {float(config['uniform_fraction']):.0%} uniform{jit}"
    if pick == "depth":
        return f"random depth pick{jit}"
    return f"random {pick} pick"


def label(method: str, config: dict | None = None) -> str:
    """The report's name of ``method``; with the run's ``config`` (ReproduceConfig fields), the
    rows whose settings are flags (the headline, multistep TD3-BC, the recording policy) name
    them, so a table read alone says which configuration it shows."""
    if AT in method:
        stem = method.split(AT, 1)[0]
        return f"{label(stem, config)}, {interval_words(interval_of(method))}"
    if method.endswith(PACKED):
        return f"{label(method.removesuffix(PACKED), config)} (packed)"
    if method.endswith(UNSEEN):
        return f"{label(method.removesuffix(UNSEEN), config)}, unseen family"
    latent = LATENT_ROW.match(method)
    if latent:
        return f"MARS-TD3-BC, latent dimension {latent.group(1)}"
    static = METHODS[method].label if method in METHODS else method
    if config is None or "critic" not in config:
        return static
    critic = CRITIC_NAMES.get(config["critic"], f"{config['critic']} critic")
    gamma = f"gamma {_g(float(config['discount']))}"
    k, r = int(config.get("candidates", 0)), int(config.get("refine_iters", 0))
    if method == "mars_td3bc":
        m = int(config.get("map_proposals", 0))
        drawn = [f"{k} candidates"] * bool(k) + [f"{m} map proposals"] * bool(m)
        acting = " + ".join([*drawn, f"{r} refinement rounds"]) if drawn else "actor alone"
        if k and config.get("flip_average"):
            acting += ", mirror-averaged crops"
        if (k or m) and config.get("failure_memory"):
            acting += ", failure memory"
        return f"MARS-TD3-BC ({critic}, {gamma}, {acting})"
    if method == "mars_td3bc_actor":
        return f"MARS-TD3-BC ({critic}, {gamma}), actor alone"
    if method == "multistep_td3bc":
        return f"Multistep TD3-BC ({critic}, {gamma})"
    if method == "random_data":
        return f"{_recorder(config)} (recorded the data)"
    return static


def mean_std(values: list[float]) -> dict:
    """Mean and sample std (ddof 1; 0 for a single value) of per-seed values."""
    a = np.asarray(values, dtype=float)
    return {
        "mean": float(a.mean()),
        "std": float(a.std(ddof=1)) if len(a) > 1 else 0.0,
        "per_seed": [float(x) for x in a],
    }


def aggregate_methods(evals: list[dict], config: dict | None = None) -> dict[str, dict]:
    """``evals``: rows with method, seed, eval (folder) -> per method, mean / std over seeds.
    ``config``: the run's ReproduceConfig fields, for the labels (:func:`label`)."""
    by: dict[str, list[dict]] = {}
    for e in evals:
        info = json.loads((Path(e["eval"]) / "eval_info.json").read_text())
        by.setdefault(e["method"], []).append(e | {"agg": info["aggregated"]})
    out = {}
    for method, rows in by.items():
        res = {"label": label(method, config), "seeds": [r["seed"] for r in rows]}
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
    if config is not None and "random" in out and "random_data" not in out:
        # no separate recording policy: the depth pick recorded the data (pick=depth, no jitter)
        for m in ("random", f"random{PACKED}"):
            if m in out:
                out[m]["label"] = label(m).replace("(floor)", "(floor; recorded the data)")
    return out


def _name(methods: dict, m: str) -> str:
    return methods[m].get("label", label(m)) if m in methods else label(m)


def _level(key: str, text: str, value: float | None, target: float | None) -> dict:
    """A condition "value >= target"; value None: not evaluated (met None). A mean that
    equals its target up to float rounding (0.85 from per-seed rates) counts as reaching it."""
    if value is None:
        return {
            "key": key,
            "condition": text,
            "kind": "level",
            "value": None,
            "target": target,
            "met": None,
            "short_by": None,
        }
    return {
        "key": key,
        "condition": text,
        "kind": "level",
        "value": float(value),
        "target": float(target),
        "met": bool(value >= target - 1e-12),
        "short_by": float(max(0.0, target - value)),
    }


def _lead(key: str, what: str, methods: dict, head: str, metric: str, among) -> dict:
    """A condition "``head``'s ``metric`` >= MARGIN above the best of ``among`` present"; none
    present: not evaluated. Records every lead, not only the best's. Each lead is paired: the
    headline's mean over the scene sets the other row met (the first ones; all of them when
    every row ran every seed)."""
    others = [m for m in among if m in methods]

    def lead(m: str) -> float:
        return _paired(methods[head], methods[m], metric)

    if not others:
        c = _level(key, f"{metric.upper()} lead over the best {what} (none run)", None, MARGIN)
        return c | {"kind": "lead", "reference": None, "reference_value": None, "leads": {}}
    best = max(others, key=lambda k: methods[k][metric]["mean"])
    best_v = methods[best][metric]["mean"]
    text = f"{metric.upper()} lead over the best {what}, {_name(methods, best)} at {best_v:.3f}"
    c = _level(key, text, lead(best), MARGIN)
    leads = {m: lead(m) for m in others}
    return c | {"kind": "lead", "reference": best, "reference_value": best_v, "leads": leads}


def goal_check(methods: dict[str, dict], method: str = HEADLINE) -> dict:
    """``method`` (the headline MARS-TD3-BC, means over training seeds) against the grasp
    issue's goal, one condition per line of it: GSR and DR >= GOAL_PILE on the pile; GSR >=
    GOAL_PACKED on the packed layout; MSR >= the oracle's minus MSR_TOLERANCE, and >= MARGIN
    above the best single-step baseline; GSR and DR >= MARGIN above the best of
    COMPARISON_METHODS. A condition whose rows were not run is "not evaluated" (met None), and
    the goal is met only when every condition is. {} when ``method`` was not evaluated."""
    if method not in methods:
        return {}
    r = methods[method]
    packed_gsr = methods[method + PACKED]["gsr"]["mean"] if method + PACKED in methods else None
    conditions = [
        _level("pile_gsr", "GSR on the pile", r["gsr"]["mean"], GOAL_PILE),
        _level("pile_dr", "DR on the pile", r["dr"]["mean"], GOAL_PILE),
        _level("packed_gsr", "GSR on the packed layout", packed_gsr, GOAL_PACKED),
    ]
    tol = _g(MSR_TOLERANCE)
    if "oracle" in methods:
        o = methods["oracle"]["msr"]["mean"]
        text = f"MSR within {tol} of the oracle's ({o:.3f}; MSR ≥ oracle − {tol})"
        c = _level("msr_oracle", text, r["msr"]["mean"], o - MSR_TOLERANCE)
        conditions.append(c | {"reference": "oracle", "reference_value": o})
    else:
        text = f"MSR within {tol} of the oracle's (oracle not run)"
        conditions.append(_level("msr_oracle", text, None, None))
    conditions.append(
        _lead("lead_msr", "single-step baseline", methods, method, "msr", SINGLE_STEP_METHODS)
    )
    for m in ("gsr", "dr"):
        conditions.append(
            _lead(f"lead_{m}", "baseline or ablation", methods, method, m, COMPARISON_METHODS)
        )
    return {
        "method": method,
        "label": _name(methods, method),
        "conditions": conditions,
        "met": all(c["met"] is True for c in conditions),
        "comparison_methods": [m for m in COMPARISON_METHODS if m in methods],
        "single_step_methods": [m for m in SINGLE_STEP_METHODS if m in methods],
    }


def _paired(head: dict, other: dict, metric: str) -> float:
    """``head``'s ``metric`` lead over ``other`` on the same scenes: a row of fewer
    evaluations (the comparison seeds) met the first of the headline's scene sets, so the
    headline's mean is over those first ones."""
    n = len(other[metric]["per_seed"])
    return float(np.mean(head[metric]["per_seed"][:n]) - other[metric]["mean"])


def _paired_lead(head: dict, other: dict) -> dict:
    """``head``'s GSR and DR leads over ``other`` (:func:`_paired`); ``seeds``: how many scene
    sets were paired."""
    out = {k: _paired(head, other, k) for k in ("gsr", "dr")}
    return out | {"seeds": min(len(other["gsr"]["per_seed"]), len(head["gsr"]["per_seed"]))}


EVAL_NOISE = 0.035
"""About the noise of one 15-round evaluation's GSR (the project's measure)."""
PAIRED_BAND = round(math.sqrt(2) * EVAL_NOISE, 3)
"""The noise band of the difference of two such evaluations on the same scenes."""


def lerobot_train_check(methods: dict[str, dict], method: str = HEADLINE) -> dict:
    """Row :data:`LEROBOT_TRAINED` (the headline trained by lerobot-train) against the
    headline's first training seed, on the same scenes, under each interval it ran: GSR and DR
    of each and the differences; met where every GSR difference lies within
    :data:`PAIRED_BAND`. ``{}`` for a run without the row."""
    rows = []
    for name in sorted(m for m in methods if m.split(AT, 1)[0] == LEROBOT_TRAINED):
        interval = name.split(AT, 1)[1] if AT in name else PROTOCOL
        head = methods.get(method if interval == PROTOCOL else f"{method}{AT}{interval}")
        if head is None:
            continue
        row, first = methods[name], {k: head[k]["per_seed"][0] for k in ("gsr", "dr")}
        got = {k: row[k]["mean"] for k in ("gsr", "dr")}
        rows.append({
            "interval": interval,
            "lerobot_train": got,
            "headline_first_seed": first,
            "gsr_diff": got["gsr"] - first["gsr"],
            "dr_diff": got["dr"] - first["dr"],
            "rounds": row["rounds"],
        })  # fmt: skip
    if not rows:
        return {}
    met = all(abs(r["gsr_diff"]) <= PAIRED_BAND + 1e-9 for r in rows)
    return {"rows": rows, "band": PAIRED_BAND, "met": met}


def interval_goal_check(methods: dict[str, dict], method: str = HEADLINE) -> dict:
    """The intermittent-control goal, one condition per line of it: the phase-aware oracle's DR
    >= GOAL_ORACLE under U{1..16} and every 8 waypoints; the headline's GSR and DR >=
    GOAL_RANDOM under U{1..16}; under the fixed protocol its pile GSR >= GOAL_FIXED, packed GSR
    >= GOAL_PACKED and MSR within MSR_TOLERANCE of the oracle's; dense-observation TD3-BC's GSR
    above vanilla's under U{1..16}. Conditions whose rows did not run are "not evaluated".
    Also the headline's lead over each row of ORDERING under U{1..16} (the paper's ordering,
    reported, not a condition; on the same scenes, :func:`_paired_lead`). {} when the headline
    has no U{1..16} row."""
    head = at(method, RANDOM)
    if head not in methods:
        return {}

    def mean(m: str, metric: str) -> float | None:
        return methods[m][metric]["mean"] if m in methods else None

    oracle_msr = mean("oracle", "msr")
    msr_target = None if oracle_msr is None else oracle_msr - MSR_TOLERANCE
    dense, vanilla = mean(at("dense_td3bc", RANDOM), "gsr"), mean(at("td3bc", RANDOM), "gsr")
    u16, f8 = interval_words(RANDOM), interval_words("fixed8")
    conditions = [
        _level("oracle_random_dr", f"oracle DR, {u16}", mean(at("oracle", RANDOM), "dr"),
               GOAL_ORACLE),
        _level("oracle_fixed8_dr", f"oracle DR, {f8}", mean(at("oracle", "fixed8"), "dr"),
               GOAL_ORACLE),
        _level("random_gsr", f"GSR, {u16}", mean(head, "gsr"), GOAL_RANDOM),
        _level("random_dr", f"DR, {u16}", mean(head, "dr"), GOAL_RANDOM),
        _level("fixed_gsr", "GSR, fixed protocol, pile", mean(method, "gsr"), GOAL_FIXED),
        _level("fixed_packed_gsr", "GSR, fixed protocol, packed", mean(method + PACKED, "gsr"),
               GOAL_PACKED),
        _level("fixed_msr", f"MSR, fixed protocol, within {_g(MSR_TOLERANCE)} of the oracle's",
               mean(method, "msr"), msr_target),
        _level("dense_over_vanilla", f"dense-observation TD3-BC's GSR lead over vanilla, {u16}",
               None if dense is None or vanilla is None else dense - vanilla, 0.0)
        | {"kind": "positive"},
    ]  # fmt: skip
    lead = conditions[-1]
    if lead["value"] is not None:  # strictly above: a tie is no lead
        lead["met"] = lead["value"] > 0
    leads = {m: _paired_lead(methods[head], methods[at(m, RANDOM)]) for m in ORDERING
             if at(m, RANDOM) in methods}  # fmt: skip
    return {
        "method": head,
        "label": _name(methods, head),
        "conditions": conditions,
        "met": all(c["met"] is True for c in conditions),
        "leads": leads,
    }


WRIST_ORACLE = {"test": 0.95, "unseen": 0.90}
"""GSR the oracle with the turning wrist must reach per object set, both layouts, under the
protocol and under U{1..16} (the wrist issue's ceiling)."""
WRIST_HEADLINE = {("pile", "test"): 0.94, ("packed", "test"): 0.92, ("pile", "unseen"): 0.85}
"""GSR (and, on the test objects, DR) the headline must reach per (layout, objects), under the
protocol and under U{1..16}."""
RULE_MARGIN = 0.03
"""GSR lead the headline must have over the heightmap rule on every split, same scenes."""
RULE = "heightmap_oracle"


def _wrist_split(methods: dict, method: str, layout: str, objects: str, interval: str) -> list:
    """:func:`wrist_goal_check`'s conditions on one split and interval."""
    where = f"{objects} {layout}, " + (
        "protocol" if interval == PROTOCOL else interval_words(interval)
    )
    tag = f"{layout}_{objects}_{interval}"
    o, h, r = (methods.get(at(split_row(m, layout, objects), interval))
               for m in ("oracle", method, RULE))  # fmt: skip
    out = [_level(f"oracle_{tag}", f"oracle GSR, {where}", o and o["gsr"]["mean"],
                  WRIST_ORACLE[objects])]  # fmt: skip
    target = WRIST_HEADLINE.get((layout, objects))
    if target is None:
        return out
    for metric in ("gsr", "dr") if objects == "test" else ("gsr",):
        value = h and h[metric]["mean"]
        out.append(_level(f"{metric}_{tag}", f"{metric.upper()}, {where}", value, target))
    lead = _paired(h, r, "gsr") if h and r else None
    c = _level(f"rule_{tag}", f"GSR lead over the heightmap rule, {where}", lead, RULE_MARGIN)
    c["kind"] = "lead"
    if h and r:
        c["seeds"] = min(len(h["gsr"]["per_seed"]), len(r["gsr"]["per_seed"]))
    return [*out, c]


def wrist_goal_check(methods: dict[str, dict], method: str = HEADLINE) -> dict:
    """The turning wrist's goal, per split (layout, objects) and interval (protocol,
    U{1..16}): the oracle's GSR >= WRIST_ORACLE; the headline's GSR (and DR on the test
    objects) >= WRIST_HEADLINE; its paired GSR lead over the heightmap rule >= RULE_MARGIN
    (:func:`_paired`; ``seeds``: the scene sets both met). Conditions whose rows did not run
    are "not evaluated". {} when the headline has no row at all."""
    if method not in methods:
        return {}
    conditions = [
        c
        for layout, objects in SPLITS
        for interval in (PROTOCOL, RANDOM)
        for c in _wrist_split(methods, method, layout, objects, interval)
    ]
    return {
        "method": method,
        "label": _name(methods, method),
        "conditions": conditions,
        "met": all(c["met"] is True for c in conditions),
    }


STUDY_METHODS = ("oracle", HEADLINE, "multistep_td3bc")
"""The interval study's rows (``grasp_mars.experiments.pipeline.STUDY_METHODS``)."""


def _point(row: dict, rounds: int | None) -> dict:
    """A study's point: the GSR, DR and MSR of the first training seed's (or the first scenes')
    evaluation over its first ``rounds`` rounds (a table's row has more rounds than a study's
    point; round i is the same scene in both). Without the evaluation folder (a summary.json
    read back), its per-seed values."""
    from types import SimpleNamespace

    from grasp_mars.rollout import metrics

    dirs = row.get("eval_dirs") or []
    info = Path(dirs[0]) / "eval_info.json" if dirs else None
    per_round = json.loads(info.read_text()).get("per_round") if info and info.is_file() else None
    if not per_round:
        return {m: float(row[m]["per_seed"][0]) for m in METRICS}
    rs = [SimpleNamespace(**r) for r in per_round[:rounds]]
    return {
        "gsr": float(metrics.grasp_success_rate(rs)),
        "dr": float(metrics.declutter_rate(rs)),
        "msr": float(metrics.motion_smooth_ratio(rs)),
        "rounds": len(rs),
    }


def studies(methods: dict[str, dict], latent_dim: int = 8, rounds: int | None = None) -> dict:
    """The two sensitivity studies from the aggregated rows, on the first training seed (the
    scripted rows: the first seed's scenes), each point over the first ``rounds`` rounds (the
    run's study_rounds; None: all):

    * ``interval``: per row of STUDY_METHODS, per interval it ran under (``fixed4`` ..
      ``random16``), its point;
    * ``latent_dim``: per MARS latent size, MARS-TD3-BC's point under the interval the study
      ran under (``latent_interval``); ``latent_dim`` is the headline's own size.

    Empty parts when the study did not run."""
    interval: dict[str, dict] = {}
    for m in STUDY_METHODS:
        points = {
            interval_of(name): _point(r, rounds)
            for name, r in methods.items()
            if name.split(AT, 1)[0] == m
        }
        if len(points) > 1:
            interval[m] = dict(sorted(points.items(), key=lambda kv: interval_parts(kv[0])))
    latent: dict[str, dict] = {}
    where = None
    for name, r in methods.items():
        stem = name.split(AT, 1)[0]
        found = LATENT_ROW.match(stem)
        if found:
            latent[found.group(1)] = _point(r, rounds)
            where = interval_of(name)
    if latent and at(HEADLINE, where) in methods:
        latent[str(latent_dim)] = _point(methods[at(HEADLINE, where)], rounds)
    latent = dict(sorted(latent.items(), key=lambda kv: int(kv[0])))
    return {"interval": interval, "latent_dim": latent, "latent_interval": where}


def gate_checks(diagnostics: dict[str, dict]) -> dict[str, dict]:
    """Per diagnosed policy, each of :data:`GATES` its diagnostics gave: value, target and met
    (None when the value is NaN: a class was empty, nothing to rank); plus the number of
    near-object interactions the near-object AUC is over. Rows without ``gates`` (older
    diagnostics) come back empty, not as a KeyError."""
    out: dict[str, dict] = {}
    for m, d in diagnostics.items():
        g = d.get("gates") or {}
        row: dict = {}
        for k, _, target in GATES:
            if g.get(k) is None:
                continue
            v = float(g[k])
            met = bool(v >= target) if math.isfinite(v) else None
            row[k] = {"value": v, "target": target, "met": met}
        if g.get("near_object_interactions") is not None:
            row["near_object_interactions"] = int(g["near_object_interactions"])
        out[m] = row
    return out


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
    evals: list[dict], first_seed: int, encoded: str | Path, candidates: int = 0
) -> tuple[dict[str, dict], dict[str, str]]:
    """:func:`~grasp_mars.analysis.diagnostics.policy_diagnostics` of the first seed's
    interaction-level policies, each with the candidates it acts with
    (:func:`diagnosed_candidates`, recorded as ``candidates_ranked``), and the reasons of those
    that could not be diagnosed (e.g. a diverged critic's NaN values: no ranking to give),
    which the report lists instead of stopping."""
    from grasp_mars.analysis.diagnostics import policy_diagnostics

    diagnostics: dict[str, dict] = {}
    skipped: dict[str, str] = {}
    for e in evals:
        m = e["method"]
        k = diagnosed_candidates(m, candidates)
        if e["seed"] != first_seed or not e["dir"] or k is None or m in diagnostics:
            continue
        try:
            diagnostics[m] = dict(policy_diagnostics(e["dir"], encoded, candidates=k))
            diagnostics[m]["candidates_ranked"] = k
        except ValueError as err:
            skipped[m] = str(err)
            print(f"diagnostics of {m} skipped: {err}")
    return diagnostics, skipped


def round_decisions(eval_dir: str | Path) -> dict:
    """How a row's evaluation rounds went: per round, its decisions (observations acted on) and
    the sim seconds it ran against its time limit (30 s per object); its grasp attempts."""
    from grasp_mars.rollout.loop import SECONDS_PER_OBJECT

    rounds = read_json_dict(Path(eval_dir) / "eval_info.json").get("per_round") or []
    if not rounds:
        raise ValueError(f"{eval_dir}: no rounds")
    mean = lambda k: float(np.mean([r[k] for r in rounds]))  # noqa: E731
    return {
        "decisions_per_round": mean("interactions"),
        "sim_s_per_round": mean("total_s"),
        "time_limit_s_per_round": SECONDS_PER_OBJECT * mean("objects"),
        "attempts": int(sum(r["attempts"] for r in rounds)),
        "rounds": len(rounds),
    }


def single_step_checks(evals: list[dict], first_seed: int, encoded: str | Path) -> dict:
    """Why the single-step baselines grasp what they grasp, first seed: per row of
    :data:`SINGLE_STEP_METHODS` (its interval rows included), the actor's gripper and target
    on the held-out decisions
    (:func:`~grasp_mars.analysis.diagnostics.single_step_diagnostics`, once per folder) and
    how its evaluation rounds ended (:func:`round_decisions`)."""
    from grasp_mars.analysis.diagnostics import single_step_diagnostics

    out: dict[str, dict] = {}
    by_dir: dict[str, dict] = {}
    for e in evals:
        m = e["method"]
        if e["seed"] != first_seed or not e["dir"] or base(m) not in SINGLE_STEP_METHODS:
            continue
        if split_of(m) != ("pile", "test"):
            continue
        try:
            if e["dir"] not in by_dir:
                by_dir[e["dir"]] = single_step_diagnostics(e["dir"], encoded)
            out[m] = {**by_dir[e["dir"]], **round_decisions(e["eval"])}
        except ValueError as err:
            print(f"single-step check of {m} skipped: {err}")
    return out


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


def _train_summary(folder: str | Path) -> dict:
    p = Path(folder) / "train_summary.json"
    return json.loads(p.read_text()) if p.is_file() else {}


def training_costs(methods: dict[str, dict], encoder_dir: str | Path | None = None) -> dict:
    """How each trained pile row was trained, and its wall time per training seed: lerobot-train
    for the lerobot baselines (steps, batch, parameters, data, epochs, from their record),
    grasp-mars-train for ours (plus, for MARS-TD3-BC rows, the MARS model each read). The
    actor-alone and packed rows reuse the headline's folders and are left out. ``encoder``:
    the shared depth encoder's wall time (minutes), which every grasp-mars-train row reads."""
    from grasp_mars.experiments.lerobot_stages import training_record

    rows: dict[str, dict] = {}
    for m, r in methods.items():
        dirs = list(dict.fromkeys(r["policy_dirs"]))
        reused = m in METHODS and METHODS[m].reuses  # the headline's folders
        if split_of(m) != ("pile", "test") or reused or not dirs:
            continue
        records = [training_record(d) for d in dirs]
        if all(records):
            rec = records[0]
            rows[m] = {
                "trained_by": "lerobot-train",
                "data": f"{rec['dataset_episodes']:,} interactions ({rec['episodes']})",
                "steps": rec["steps"],
                "batch_size": rec["batch_size"],
                "epochs": rec["epochs"],
                "parameters": rec["parameters"],
                "wall_min": mean_std([x["wall_s"] / 60 for x in records]),
                "mars_wall_min": None,
            }
            continue
        summaries = [_train_summary(d) for d in dirs]
        if not all(s.get("final", {}).get("wall_s") for s in summaries):
            continue
        first = summaries[0]
        mars = [(s.get("config", {}).get("policy") or {}).get("mars_path") for s in summaries]
        mars_walls = [_train_summary(p).get("final", {}).get("wall_s") for p in mars if p]
        rows[m] = {
            "trained_by": "grasp-mars-train",
            "data": f"{first.get('transitions_train', 0):,} {first.get('transition', '')} "
            "transitions".replace("  ", " "),
            "steps": first["steps"],
            "batch_size": first.get("config", {}).get("batch_size"),
            "epochs": None,
            "parameters": None,
            "wall_min": mean_std([s["final"]["wall_s"] / 60 for s in summaries]),
            "mars_wall_min": mean_std([w / 60 for w in mars_walls])
            if all(mars_walls) and mars_walls
            else None,
        }
    enc = _train_summary(encoder_dir).get("final", {}).get("wall_s") if encoder_dir else None
    return {"rows": rows, "encoder_wall_min": enc / 60 if enc else None}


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


def write_pretrained(
    results_dir: Path, enc_dir: Path, policy_dir: Path, acting: dict | None = None
) -> dict:
    """``results_dir/pretrained/``: the encoder, MARS and MARS-TD3-BC of ``policy_dir`` (its
    ``mars/`` inside), if together at most :data:`PRETRAINED_LIMIT_MB`. ``acting``: config
    fields (candidates, refine_iters) written into the copy's ``config.json``, because the
    report's headline acts with settings its evaluation passed as flags, and the shipped
    folder must act as the headline when evaluated alone. Built in a staging folder, so an
    existing copy is replaced only by a complete one. Returns MB per model, or
    ``{"skipped": why}``."""
    pre = results_dir / "pretrained"
    staging = results_dir / "pretrained.tmp"
    if staging.exists():
        shutil.rmtree(staging)
    copy_pretrained(enc_dir, staging / "encoder")
    copy_pretrained(policy_dir / "mars", staging / "mars")
    copy_pretrained(policy_dir, staging / "mars_td3bc")
    config = staging / "mars_td3bc" / "config.json"
    if acting and config.is_file():
        config.write_text(json.dumps(json.loads(config.read_text()) | acting, indent=4) + "\n")
    total = dir_mb(staging)
    if total > PRETRAINED_LIMIT_MB:
        shutil.rmtree(staging)
        return {"skipped": f"{total:.1f} MB > {PRETRAINED_LIMIT_MB} MB"}
    if pre.exists():
        shutil.rmtree(pre)
    staging.rename(pre)
    return {k: round(dir_mb(pre / k), 2) for k in ("encoder", "mars", "mars_td3bc")}
