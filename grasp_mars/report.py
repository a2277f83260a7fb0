"""The reproduction report: ``REPORT.md``, ``summary.json``, figures and ``pretrained/``.

Everything here is computed from the folders ``grasp-mars-reproduce`` wrote: evaluation
folders (``eval_info.json``), training folders (``train_log.jsonl``, ``train_summary.json``),
MARS analyses (``mars_analysis.json``, ``tsne.png``) and Rerun replays (``.rrd``).
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import shutil
from pathlib import Path

import numpy as np

from grasp_mars.constants import GRIPPER_CLOSE_AFTER
from grasp_mars.io import markdown_table, write_json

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
PRETRAINED_LIMIT_MB = 20.0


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
    ablations = ("mars_td3bc_no_v", "mars_td3bc_no_dynamics", "mars_td3bc_plain_vae")
    others = [k for k in methods if k in BASELINE_METHODS or k in ablations]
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


def _dir_mb(p: Path) -> float:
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


# ---- figures -------------------------------------------------------------------------------
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_comparison(methods: dict[str, dict], path: Path) -> None:
    """Bars: mean over seeds, error bars: std over seeds, dots: each seed."""
    plt = _plt()
    names = list(methods)
    x = np.arange(len(METRICS))
    w = 0.8 / len(names)
    fig, ax = plt.subplots(figsize=(max(8, 1.0 * len(names) + 4), 4.5))
    for k, n in enumerate(names):
        pos = x + (k - (len(names) - 1) / 2) * w
        r = methods[n]
        ax.bar(
            pos,
            [r[m]["mean"] for m in METRICS],
            w,
            yerr=[r[m]["std"] for m in METRICS],
            capsize=2,
            label=r["label"],
            color=plt.cm.tab20(k % 20),
        )
        for j, m in enumerate(METRICS):
            vals = r[m]["per_seed"]
            ax.plot([pos[j]] * len(vals), vals, "k.", ms=3)
    ax.axhline(0.9, color="grey", ls="--", lw=0.8)
    ax.set_xticks(x, [m.upper() for m in METRICS])
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("rate (bar: mean over seeds, error: std, dots: seeds)")
    ax.legend(fontsize=7, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.08))
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


MARS_CURVE_KEYS = ("loss", "recon", "kl", "dyn", "val_recon")
"""The MARS log's keys (MarsPolicy.forward's info, ``val_`` from the held-out episodes) that
``mars_learning_curves.png`` plots."""


def _log(folder: str) -> list[dict]:
    p = Path(folder) / "train_log.jsonl"
    if not p.is_file():
        return []
    return [json.loads(x) for x in p.read_text().splitlines() if x.strip()]


def plot_learning_curves(
    runs: dict[str, list[str]], keys: list[str], path: Path, title: str
) -> None:
    """One panel per log key; one line per method (mean over seeds, band = min..max)."""
    plt = _plt()
    fig, axes = plt.subplots(1, len(keys), figsize=(4.2 * len(keys), 3.6))
    axes = np.atleast_1d(axes)
    for method, folders in runs.items():
        logs = [_log(f) for f in folders]
        logs = [lg for lg in logs if lg]
        if not logs:
            continue
        for ax, k in zip(axes, keys, strict=True):
            series = [[(h["step"], h[k]) for h in lg if k in h] for lg in logs]
            series = [s for s in series if s]
            if not series:
                continue
            n = min(len(s) for s in series)
            steps = np.array([p[0] for p in series[0][:n]])
            vals = np.array([[p[1] for p in s[:n]] for s in series], dtype=float)
            line = ax.plot(steps, vals.mean(0), label=label(method), lw=1.2)[0]
            ax.fill_between(steps, vals.min(0), vals.max(0), color=line.get_color(), alpha=0.2)
    for ax, k in zip(axes, keys, strict=True):
        ax.set_title(k)
        ax.set_xlabel("update")
        if k in ("q_mean", "critic_loss", "loss", "recon"):
            ax.set_yscale("symlog", linthresh=1.0)
    axes[0].legend(fontsize=6)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def hand_paths(rrd: str | Path) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """(executed hand path per sequence, commanded waypoints per sequence) of a round replay."""
    import rerun as rr

    rec = rr.dataframe.load_recording(str(rrd))

    def read(entity: str, comp: str) -> list[np.ndarray]:
        table = rec.view(index="sim_time", contents=entity).select().read_all()
        cols = [c for c in table.column_names if c.startswith(entity) and c.endswith(comp)]
        if not cols:
            return []
        out = []
        for cell in table.column(cols[0]).to_pylist():
            if not cell:
                continue
            for item in cell:
                arr = np.asarray(item, dtype=float)
                if arr.ndim == 2 and len(arr):
                    out.append(arr)
                elif arr.ndim == 1 and arr.size == 3:
                    out.append(arr[None])
        return out

    hand = read("/world/hand", "strips")
    plan = read("/world/plan", "strips")
    return hand, plan


def plot_paths(replays: dict[str, str], path: Path) -> None:
    """Top (x-y) and side (x-z) views of round 0's hand paths, one column per method."""
    plt = _plt()
    fig, axes = plt.subplots(2, len(replays), figsize=(3.2 * len(replays), 6), squeeze=False)
    for j, (method, rrd) in enumerate(replays.items()):
        hand, plan = hand_paths(rrd)
        for seg in hand:
            axes[0, j].plot(seg[:, 0], seg[:, 1], lw=0.8)
            axes[1, j].plot(seg[:, 0], seg[:, 2], lw=0.8)
        for seg in plan:
            axes[0, j].plot(seg[:, 0], seg[:, 1], "k.", ms=2)
            axes[1, j].plot(seg[:, 0], seg[:, 2], "k.", ms=2)
        axes[0, j].set_title(label(method), fontsize=8)
        axes[0, j].set_xlabel("x (m)")
        axes[0, j].set_ylabel("y (m)")
        axes[1, j].set_xlabel("x (m)")
        axes[1, j].set_ylabel("z (m)")
        axes[0, j].set_aspect("equal", adjustable="datalim")
    fig.suptitle(
        "evaluation round 0: executed hand path (lines, one colour per sequence), "
        "commanded waypoints (dots)",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---- the report ----------------------------------------------------------------------------
def _fmt(d: dict | None, nd: int = 3) -> str:
    if not d:
        return "-"
    return f"{d['mean']:.{nd}f} ± {d['std']:.{nd}f}"


def write_report(
    cfg,
    results_dir: Path,
    data_dir: Path,
    enc_dir: Path,
    encoded: Path,
    probe_dir: Path,
    mars_runs: list[dict],
    evals: list[dict],
    timings: dict,
) -> dict:
    results_dir.mkdir(parents=True, exist_ok=True)
    fig_dir = results_dir / "figures"
    fig_dir.mkdir(exist_ok=True)
    methods = aggregate_methods(evals)
    ablations = ("mars_td3bc_no_v", "mars_td3bc_no_dynamics", "mars_td3bc_plain_vae")
    goal = {
        m: goal_check(methods, method=m)
        for m in methods
        if m.startswith("mars_td3bc") and m not in ablations
    }

    # MARS analyses: mean / std over seeds per variant
    ablation = {}
    for v in dict.fromkeys(r["variant"] for r in mars_runs):
        rows = [r for r in mars_runs if r["variant"] == v]
        an = [json.loads((Path(r["analysis"]) / "mars_analysis.json").read_text()) for r in rows]
        ablation[v] = {
            "recon_error_cm": mean_std([a["recon_error_cm"] for a in an]),
            "latent_delta_spearman": mean_std([a["latent_delta_spearman"] for a in an]),
            "mars_dirs": [r["dir"] for r in rows],
        }
        shutil.copyfile(Path(rows[0]["analysis"]) / "tsne.png", fig_dir / f"tsne_{v}.png")

    # figures
    plot_comparison(methods, fig_dir / "comparison.png")
    td_runs = {m: r["policy_dirs"] for m, r in methods.items() if r["policy_dirs"]}
    td_runs = {m: d for m, d in td_runs.items() if "_c" not in m.removeprefix("mars_td3bc")}
    plot_learning_curves(
        td_runs,
        ["q_mean", "critic_loss", "bc_loss"],
        fig_dir / "learning_curves.png",
        "TD3-BC training (mean over seeds; band = min..max)",
    )
    mars_curves = {f"MARS {v}": a["mars_dirs"] for v, a in ablation.items()}
    mars_keys = [
        k for k in MARS_CURVE_KEYS if any(k in h for d in mars_runs[:1] for h in _log(d["dir"]))
    ]
    if mars_keys:
        plot_learning_curves(
            mars_curves,
            mars_keys,
            fig_dir / "mars_learning_curves.png",
            "MARS training (mean over seeds; band = min..max)",
        )
    first_seed = cfg.seeds[0]
    replays = {}
    for m in ("mars_td3bc", "multistep_td3bc", "td3bc", "dense_td3bc", "oracle", "random"):
        for e in evals:
            if e["method"] == m and e["seed"] in (first_seed, None):
                rrd = Path(e["eval"]) / "replays" / "round_000.rrd"
                if rrd.is_file():
                    replays[m] = str(rrd)
    if replays:
        plot_paths(replays, fig_dir / "replay_paths.png")

    # pretrained
    pre = results_dir / "pretrained"
    mars0 = next(
        (r for r in evals if r["method"] == "mars_td3bc" and r["seed"] == first_seed), None
    )
    pretrained = {}
    if mars0 is not None:
        src = Path(mars0["dir"])
        staging = results_dir / "pretrained.tmp"
        if staging.exists():
            shutil.rmtree(staging)
        copy_pretrained(enc_dir, staging / "encoder")
        copy_pretrained(src / "mars", staging / "mars")
        copy_pretrained(src, staging / "mars_td3bc")
        total = _dir_mb(staging)
        if total <= PRETRAINED_LIMIT_MB:
            if pre.exists():
                shutil.rmtree(pre)
            staging.rename(pre)
            pretrained = {k: round(_dir_mb(pre / k), 2) for k in ("encoder", "mars", "mars_td3bc")}
        else:
            shutil.rmtree(staging)
            pretrained = {"skipped": f"{total:.1f} MB > {PRETRAINED_LIMIT_MB} MB"}

    diagnostics: dict[str, dict] = {}
    diagnostic_errors: dict[str, str] = {}
    for e in evals:
        if (
            e["seed"] == first_seed
            and e["dir"]
            and (
                e["method"] in LABELS
                and e["method"].startswith("mars_td3bc")
                or e["method"] == "multistep_td3bc"
            )
        ):
            try:
                diagnostics[e["method"]] = policy_diagnostics(e["dir"], encoded)
            except ValueError as err:  # e.g. a diverged critic's NaN values: no ranking to give
                diagnostic_errors[e["method"]] = str(err)
                print(f"diagnostics of {e['method']} skipped: {err}")

    gen = json.loads((data_dir / "generate_stats.json").read_text())["stats"]
    probe = json.loads((probe_dir / "probe.json").read_text())
    first_info = json.loads((Path(evals[0]["eval"]) / "eval_info.json").read_text())
    summary = {
        "methods": {
            m: {
                k: r[k]
                for k in (
                    "label",
                    "seeds",
                    *METRICS,
                    "mean_jerk_m_s3",
                    "time_per_object_s",
                    "rounds",
                )
            }
            for m, r in methods.items()
        },
        "goal": goal,
        "ablation": {
            v: {k: a[k] for k in ("recon_error_cm", "latent_delta_spearman")}
            for v, a in ablation.items()
        },
        "dataset": {
            "rounds": gen["rounds"],
            "frames": gen["frames"],
            "attempts": gen["attempts"],
            "successes": gen["successes"],
            "gsr": gen["gsr"],
            "mb": gen["bytes"] / 1e6,
            "generate_wall_s": gen["wall_s_this_run"],
        },
        "encoder_probe": {k: probe.get(k) for k in ("trained_xy_error_m", "random_xy_error_m")},
        "diagnostics_first_seed": diagnostics,
        "diagnostics_skipped": diagnostic_errors,
        "pretrained_mb": pretrained,
        "config": {k: getattr(cfg, k) for k in cfg.__dataclass_fields__},
        "wall_s": timings,
        "hardware": hardware(),
        "versions": first_info.get("versions", {}),
    }
    write_json(results_dir / "summary.json", summary)
    text = render(summary, methods, ablation, probe_dir, results_dir, replays, cfg, diagnostics)
    (results_dir / "REPORT.md").write_text(text)
    print(f"wrote {results_dir / 'REPORT.md'} and {results_dir / 'summary.json'}")
    return summary


def _order(methods: dict) -> list[str]:
    first = ["mars_td3bc", *[m for m in methods if m.startswith("mars_td3bc_c")]]
    first += ["mars_td3bc_gf", *[m for m in methods if m.startswith("mars_td3bc_gf_c")]]
    rest = [
        *BASELINE_METHODS,
        "mars_td3bc_no_v",
        "mars_td3bc_no_dynamics",
        "mars_td3bc_plain_vae",
        "oracle",
        "random",
    ]
    seen = [m for m in first + rest if m in methods]
    return seen + [m for m in methods if m not in seen]


def _command(cfg) -> str:
    """The reproduce command line that gives ``cfg`` (its non-default flags)."""
    default = type(cfg)()

    def fmt(v) -> str:
        if isinstance(v, list):
            return json.dumps(v).replace(" ", "")
        return str(v).lower() if isinstance(v, bool) else str(v)

    flags = [
        f"--{k}={fmt(v)}"
        for k in cfg.__dataclass_fields__
        if (v := getattr(cfg, k)) != getattr(default, k) and k != "overwrite_results"
    ]
    return " ".join(["grasp-mars-reproduce", *flags]) + ("" if flags else "   # = make reproduce")


def _stage_commands(cfg) -> list[str]:
    """The per-stage commands ``grasp-mars-reproduce`` runs (paths relative to output_dir)."""
    lr = f"--steps={cfg.td3bc_steps} --seed=S --policy.alpha={cfg.alpha}"
    ev = f"--rounds={cfg.rounds} --seed={cfg.eval_seed}"
    return [
        f"grasp-mars-generate --output_dir=dataset_KEY --rounds={cfg.dataset_rounds} "
        f"--workers={cfg.workers} --seed={cfg.dataset_seed} --policy.random.pick=depth",
        "grasp-mars-train-encoder --dataset.root=dataset_KEY --output_dir=encoder_KEY "
        f"--steps={cfg.encoder_steps} --seed=0",
        "grasp-mars-encode --dataset.root=dataset_KEY --encoder.path=encoder_KEY "
        "--output_dir=encoded_KEY",
        "grasp-mars-probe-encoder --dataset.root=dataset_KEY --encoder.path=encoder_KEY "
        "--output_dir=probe_KEY --frames=all --test_fraction=0.25",
        "grasp-mars-train --policy.type=mars --dataset.root=encoded_KEY "
        f"--steps={cfg.mars_steps} --seed=S --policy.encoder_states={cfg.mars_encoder_states} "
        "[ABLATION FLAGS] --output_dir=mars_VARIANT_KEY",
        "grasp-mars-analyze-mars --policy.path=mars_VARIANT_KEY --dataset.root=encoded_KEY "
        "--output_dir=analysis_mars_VARIANT_KEY",
        "grasp-mars-train --policy.type=mars_td3bc --policy.mars_path=mars_VARIANT_KEY "
        f"--dataset.root=encoded_KEY {lr} --output_dir=mars_td3bc_VARIANT_KEY",
        f"grasp-mars-train --policy.type=BASELINE --dataset.root=encoded_KEY {lr} "
        "--output_dir=BASELINE_KEY",
        f"grasp-mars-eval --policy.path=POLICY {ev} --output_dir=eval_KEY_METHOD",
        f"grasp-mars-eval --policy.type=oracle {ev} --output_dir=eval_KEY_oracle",
        f"grasp-mars-eval --policy.type=random --policy.random.pick=depth {ev} "
        "--output_dir=eval_KEY_random",
    ]


def render(summary, methods, ablation, probe_dir, results_dir, replays, cfg, diagnostics) -> str:
    g = summary["goal"]
    d = summary["dataset"]
    rows = []
    for m in _order(methods):
        r = methods[m]
        rows.append(
            [
                r["label"],
                len(r["seeds"]) if r["seeds"][0] is not None else "-",
                r["rounds"],
                _fmt(r["gsr"]),
                _fmt(r["dr"]),
                _fmt(r["msr"]),
                _fmt(r["mean_jerk_m_s3"], 1),
                _fmt(r["time_per_object_s"], 1),
            ]
        )
    main_table = markdown_table(
        ["method", "seeds", "rounds", "GSR", "DR", "MSR", "jerk (m/s^3)", "s per object"], rows
    )
    abl_rows = []
    for v, a in ablation.items():
        method = "mars_td3bc" if v == "mars" else f"mars_td3bc_{v}"
        r = methods.get(method)
        abl_rows.append(
            [
                v,
                _fmt(a["recon_error_cm"], 2),
                _fmt(a["latent_delta_spearman"], 3),
                _fmt(r["gsr"]) if r else "-",
                _fmt(r["dr"]) if r else "-",
                _fmt(r["msr"]) if r else "-",
            ]
        )
    abl_table = markdown_table(
        [
            "MARS latent space",
            "held-out recon error (cm)",
            "latent-delta Spearman",
            "MARS-TD3-BC GSR",
            "DR",
            "MSR",
        ],
        abl_rows,
    )
    goal_rows = [
        [
            label(name),
            m.upper(),
            f"{r[m]['value']:.3f}",
            "yes" if r[m]["reaches_goal"] else f"no (short by {r[m]['short_of_goal']:.3f})",
            f"{label(r[m]['best_baseline'])} {r[m]['best_baseline_value']:.3f}"
            if r[m]["best_baseline"]
            else "- (none run)",
            f"{r[m]['lead']:+.3f}",
            "yes" if r[m]["leads_by_margin"] else "no",
        ]
        for name, r in g.items()
        for m in METRICS
    ]
    goal_table = markdown_table(
        ["method", "metric", "value", ">= 0.90", "best baseline", "lead", ">= +0.10"], goal_rows
    )
    met = ", ".join(f"{label(n)}: {'yes' if r['met'] else 'no'}" for n, r in g.items())
    diag_rows = [
        [
            label(m),
            f"{d['critic_auc']:.3f} / {d['critic_advantage_auc']:.3f}",
            f"{d['grasp_point_error_cm']:.1f} ({d['grasp_point_error_constant_cm']:.1f})",
            "{policy:.1f} / {recorded:.1f} / {constant:.1f}".format(**d["nearest_object_xy_cm"]),
            f"{d['actor_saturated']:.3f}",
            f"{d['bc_target_clipped']:.3f}" if "bc_target_clipped" in d else "-",
            f"{d['decoder_state_sensitivity_cm']:.1f}"
            if "decoder_state_sensitivity_cm" in d
            else "-",
            f"{d['nearest_object_xy_cm']['prior_samples']:.1f}"
            if "prior_samples" in d["nearest_object_xy_cm"]
            else "-",
        ]
        for m, d in diagnostics.items()
    ]
    diag_table = markdown_table(
        [
            "policy (first seed)",
            "critic AUC, Q / advantage",
            "grasp point error (constant pick) (cm)",
            "nearest object xy, policy / recorded / constant (cm)",
            "actor outputs saturated",
            "BC targets outside the MARS bounds",
            "decoder state sensitivity (cm)",
            "nearest object xy, MARS prior samples (cm)",
        ],
        diag_rows,
    )
    n_diag = next(iter(diagnostics.values()))["held_out_interactions"] if diagnostics else 0
    wall = summary["wall_s"]
    names = {
        "dataset": "dataset (inside grasp-mars-reproduce)",
        "encoder": "encoder training, encoding, probe",
        "mars": "MARS training (all variants and seeds)",
        "mars_analysis": "MARS analyses",
        "td3bc": "TD3-BC training (all policies and seeds)",
        "evaluate": "evaluations",
        "last_run_total": "sum of completed grasp-mars-reproduce runs",
    }
    wall_rows = [[names.get(k, k), f"{v / 60:.1f}"] for k, v in wall.items()]
    wall_rows.insert(
        0, ["dataset generation (generate_stats.json)", f"{d['generate_wall_s'] / 60:.1f}"]
    )
    wall_table = markdown_table(["stage", "wall (min)"], wall_rows)
    hw = summary["hardware"]
    vers = ", ".join(f"{k} {v}" for k, v in summary["versions"].items())
    probe_md = (
        (probe_dir / "probe_table.md").read_text()
        if (probe_dir / "probe_table.md").is_file()
        else ""
    )
    analysis = results_dir / "analysis.md"
    analysis_md = analysis.read_text() if analysis.is_file() else "(no results/analysis.md yet)\n"
    pre = summary["pretrained_mb"]
    pre_md = (
        "\n".join(f"- `results/pretrained/{k}/` ({v} MB)" for k, v in pre.items() if k != "skipped")
        if "skipped" not in pre
        else f"not copied: {pre['skipped']}"
    )
    seeds = cfg.seeds
    lines = [
        "# Reproducing the MARS paper's grasping comparison",
        "",
        "Generated by `grasp-mars-reproduce` (`make reproduce`) from the folders it trained and "
        "evaluated; every number below comes from the committed code. Figures are in "
        "`results/figures/`, every aggregated number in `results/summary.json`.",
        "",
        "## Setup",
        "",
        f"- Dataset: {d['rounds']} random-policy rounds (depth-pixel picks, smooth waypoint noise, "
        f"pile of 6 training objects, 6 interactions per round): {d['frames']:,} frames, "
        f"{d['attempts']:,} grasp attempts, {d['successes']:,} successes (the recording policy's "
        f"GSR {d['gsr']:.3f}), {d['mb']:.0f} MB.",
        f"- Encoder: {cfg.encoder_steps} steps; probe below. MARS: {cfg.mars_steps} steps, "
        f"encoder condition `{cfg.mars_encoder_states}`. TD3-BC: {cfg.td3bc_steps} steps, batch "
        f"128, alpha {cfg.alpha}. Training seeds {seeds} (MARS and TD3-BC alike).",
        f"- Evaluation: {cfg.rounds} pile rounds of 6 test objects, evaluation seed "
        f"{cfg.eval_seed} (the same scenes for every method), observation every 16 waypoints.",
        "",
        "## Results (mean ± std over training seeds)",
        "",
        main_table,
        "![comparison](figures/comparison.png)",
        "",
        "## Goal check",
        "",
        "Goal: MARS-TD3-BC GSR, DR and MSR >= 0.90 and >= 0.10 ahead of every baseline "
        "(TD3-BC baselines and MARS ablations).",
        "",
        goal_table,
        f"Goal met: **{met}**.",
        "",
        "## Ablation of the latent space (mean ± std over seeds)",
        "",
        abl_table,
        "t-SNE of held-out latents (first seed; colour: transition scale): "
        + ", ".join(f"[{v}](figures/tsne_{v}.png)" for v in ablation),
        "",
        f"![t-SNE MARS](figures/tsne_{next(iter(ablation))}.png)",
        "",
        "## Learning curves",
        "",
        "![TD3-BC](figures/learning_curves.png)",
        "",
        "![MARS](figures/mars_learning_curves.png)",
        "",
        "## Sample replay paths",
        "",
        (
            "![paths](figures/replay_paths.png)\n\nFull replays (first seed, every round): "
            "`outputs/reproduce/eval_*/replays/round_NNN.rrd` (`rerun FILE.rrd`)."
            if replays
            else "(no replays)"
        ),
        "",
        "## Diagnostics on the held-out episodes",
        "",
        f"{n_diag} held-out interactions (the last 10 % of episodes, unseen in training). "
        "Critic AUC: how often min(Q1, Q2) of a recorded sequence ranks a successful grasp above "
        "a failed one (0.5 = chance); advantage: the same after subtracting the mean Q of 16 "
        "other recorded sequences in that state, so only the action's value counts. Grasp point "
        "error: distance from the policy's grasp waypoint (waypoint 7) to the recorded one, over "
        "recorded successes (in brackets: always picking the training data's mean grasp point). "
        "Nearest object: xy distance from the grasp point to the nearest object centre on the "
        "table (privileged state), for the policy, the recorded picks and the constant pick. "
        "Decoder state sensitivity: how far the decoded grasp point moves when the actor's "
        "latents are decoded in shuffled states (0 = MARS ignores the scene).",
        "",
        diag_table,
        "## Encoder probe",
        "",
        probe_md,
        "## Analysis",
        "",
        analysis_md,
        "## Pretrained models",
        "",
        pre_md,
        "",
        "Re-evaluate without retraining: `grasp-mars-eval "
        "--policy.path=results/pretrained/mars_td3bc --output_dir=outputs/eval_pretrained` "
        "(the folder carries its encoder and MARS).",
        "",
        "## Commands",
        "",
        "```",
        _command(cfg),
        "```",
        "",
        "which runs, per stage (paths under `outputs/reproduce/`, KEY = a hash of the settings):",
        "",
        "```",
        *_stage_commands(cfg),
        "```",
        "",
        "ABLATION FLAGS: no_v `--policy.use_scale=false`, no_dynamics "
        "`--policy.use_dynamics=false`, plain_vae both.",
        "",
        "## Hardware, wall time, versions",
        "",
        f"- {hw['cpu']}, {hw['cpu_count']} cores, {hw['memory_gb']} GB RAM, {hw['gpu']}; "
        f"{hw['platform']}.",
        f"- Versions: {vers}.",
        "",
        "Wall time per stage, summed over every grasp-mars-reproduce run that used this output "
        "folder (here also the one-seed experiments of the analysis; cached stages add nothing; "
        "the dataset's generation excludes its final merge):",
        "",
        wall_table,
    ]
    return "\n".join(lines) + "\n"


# ---- diagnostics of an interaction-level policy on the held-out episodes ----------------------
GRASP_WAYPOINT = GRIPPER_CLOSE_AFTER  # the gripper schedule's grasp waypoint
"""The waypoint the gripper closes after (the pick point of the 4-phase sequences)."""


def auc(scores: np.ndarray, positive: np.ndarray) -> float:
    """Probability that a random positive scores above a random negative (ties count half).

    NaN when one class is empty; ValueError on NaN or infinite scores (a diverged critic: its
    ranks would be meaningless), on labels other than 0/1 (NaN included) and on mismatched
    lengths."""
    from scipy.stats import rankdata

    scores = np.asarray(scores, dtype=np.float64).reshape(-1)
    labels = np.asarray(positive).reshape(-1)
    if scores.shape != labels.shape:
        raise ValueError(f"auc: {len(scores)} scores but {len(labels)} labels")
    bad = int((~np.isfinite(scores)).sum())
    if bad:
        raise ValueError(f"auc: {bad} of {len(scores)} scores are NaN or infinite")
    if labels.dtype != bool and not np.isin(labels, (0, 1)).all():
        raise ValueError("auc: labels must be 0/1 or booleans (got NaN or other values)")
    pos = labels.astype(bool)
    n_pos, n_neg = int(pos.sum()), int((~pos).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    ranks = rankdata(scores)
    return float((ranks[pos].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def policy_diagnostics(policy_dir: str | Path, encoded_root: str | Path) -> dict:
    """For a mars_td3bc or multistep_td3bc folder, on its held-out episodes' interactions:

    * ``critic_auc``: does min(Q1, Q2) of the recorded sequence rank successful grasps above
      failed ones (0.5 = no better than chance);
    * ``grasp_point_error_cm``: distance from the policy's grasp waypoint to the recorded one,
      over successful recorded interactions (the data's own good picks for that scene);
    * ``critic_advantage_auc``: the same for Q of the recorded sequence minus the mean Q of 16
      other recorded sequences in the same state (the action's value, the state's removed);
    * ``nearest_object_xy_cm``: xy distance from the grasp waypoint to the nearest object on
      the table (privileged ``observation.environment_state``), for the policy, the recorded
      picks and a constant mean pick;
    * ``decoder_state_sensitivity_cm`` (mars_td3bc): how far the decoded grasp point moves when
      the actor's latents are decoded in shuffled states (0 = the decoder ignores the scene),
      and ``nearest_object_xy_cm["prior_samples"]``: the nearest-object distance of latents
      drawn from MARS's prior N(0, I);
    * ``actor_saturated``: share of actor outputs with |a| > 0.99 (pressed against its bounds);
    * ``bc_target_clipped`` (mars_td3bc): share of the data's encoded (z, v) outside the MARS
      bounds before clipping."""
    import torch

    from grasp_mars.control.action_space import normalised_to_world
    from grasp_mars.data import features as F
    from grasp_mars.data.chunks import load_chunks, split_by_episode
    from grasp_mars.policies.learned import load_pretrained
    from grasp_mars.policies.td3bc.training import interaction_transitions, latent_targets

    policy = load_pretrained(policy_dir).eval()
    cfg = policy.config
    if cfg.transition != "interaction" or cfg.head == "single":
        raise ValueError(f"{policy_dir}: diagnostics need an interaction-level sequence policy")
    from grasp_mars.perception.probe import objects_xy

    chunks, cols = load_chunks(encoded_root, (F.STATE, F.ENV_STATE))
    states = cols[F.STATE].astype(np.float32)
    train_cfg = json.loads((Path(policy_dir) / "train_config.json").read_text())
    _, val = split_by_episode(chunks.episode, float(train_cfg.get("val_fraction", 0.1)))
    s = torch.as_tensor(states[chunks.start[val]])
    out: dict = {"held_out_interactions": int(len(val))}
    with torch.no_grad():
        s_n = policy.normalize_state(s)
        if cfg.head == "latent":
            mars = policy.mars
            target = latent_targets(mars, chunks, states, val)
            out["bc_target_clipped"] = float((np.abs(target) > 1).mean())
            data_action = torch.as_tensor(np.clip(target, -1, 1), dtype=torch.float32)
        else:
            tr = interaction_transitions(chunks, "sequence")
            data_action = torch.as_tensor(tr.action[val])
        q1, q2 = policy.critic(s_n, data_action)
        q = torch.minimum(q1, q2)[:, 0].numpy()
        out["critic_auc"] = auc(q, chunks.success[val])
        gen = torch.Generator().manual_seed(0)
        others = []
        for _ in range(16):
            perm = torch.randperm(len(val), generator=gen)
            q1o, q2o = policy.critic(s_n, data_action[perm])
            others.append(torch.minimum(q1o, q2o)[:, 0])
        adv = q - torch.stack(others).mean(0).numpy()
        out["critic_advantage_auc"] = auc(adv, chunks.success[val])
        a = policy.actor(s_n)
        out["actor_saturated"] = float((a.abs() > 0.99).float().mean())
        seq = policy.actions_to_sequence(s, a).clamp(-1, 1).numpy()
        prior = None
        if cfg.head == "latent":
            # does the decoder read the scene? the same latents decoded in shuffled states
            perm = torch.randperm(len(val), generator=gen)
            shuffled = policy.actions_to_sequence(s[perm], a).clamp(-1, 1).numpy()
            moved = normalised_to_world(shuffled[:, GRASP_WAYPOINT]) - normalised_to_world(
                seq[:, GRASP_WAYPOINT]
            )
            out["decoder_state_sensitivity_cm"] = float(np.linalg.norm(moved, axis=1).mean() * 100)
            z = torch.randn(len(val), a.shape[1] - 1, generator=gen)
            v = mars.scale_from_unit(a[:, -1]) if mars.config.use_scale else None
            u_hat, _ = mars.decode_latent(s, z, v)
            prior = normalised_to_world(u_hat.clamp(-1, 1).numpy()[:, GRASP_WAYPOINT])
    ok = chunks.success[val].astype(bool)
    mine = normalised_to_world(seq[:, GRASP_WAYPOINT])
    recorded = normalised_to_world(chunks.actions[val, GRASP_WAYPOINT])
    err = np.linalg.norm(mine - recorded, axis=1) * 100
    out["grasp_point_error_cm"] = float(err[ok].mean()) if ok.any() else float("nan")
    out["grasp_point_xy_error_cm"] = (
        float((np.linalg.norm((mine - recorded)[:, :2], axis=1) * 100)[ok].mean())
        if ok.any()
        else float("nan")
    )
    train = np.setdiff1d(np.arange(len(chunks)), val)
    centre = normalised_to_world(chunks.actions[train, GRASP_WAYPOINT]).mean(0)
    out["grasp_point_error_constant_cm"] = (
        float((np.linalg.norm(recorded - centre, axis=1) * 100)[ok].mean())
        if ok.any()
        else float("nan")
    )
    objs = objects_xy(cols[F.ENV_STATE][chunks.start[val]], max_z_m=0.12)

    def nearest(points: np.ndarray) -> float:
        pairs = zip(points, objs, strict=True)
        d = [np.linalg.norm(o - p[:2], axis=1).min() for p, o in pairs if len(o)]
        return float(np.mean(d) * 100) if d else float("nan")

    out["nearest_object_xy_cm"] = {
        "policy": nearest(mine),
        "recorded": nearest(recorded),
        "constant": nearest(np.broadcast_to(centre, mine.shape)),
    }
    if prior is not None:
        out["nearest_object_xy_cm"]["prior_samples"] = nearest(prior)
    out["held_out_success_rate"] = float(ok.mean())
    return out
