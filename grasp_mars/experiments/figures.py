"""The report's figures: the comparison bars, the learning curves and the replayed hand paths.

Each takes what :mod:`grasp_mars.experiments.aggregate` computed (or the folders it names) and
writes one PNG; matplotlib is imported only here, with the Agg backend (no display needed).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from grasp_mars.experiments.aggregate import METRICS, label, train_log


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_comparison(
    methods: dict[str, dict], path: Path, goal: float = 0.9, title: str = ""
) -> None:
    """Bars: mean over seeds, error bars: std over seeds, dots: each seed; the dashed line is
    the headline's ``goal`` (0.90 on the pile, 0.85 on the packed layout). One layout per
    chart: the report draws the pile's methods and the packed layout's separately, so a bar
    is never compared with the same policy on other scenes."""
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
    ax.axhline(goal, color="grey", ls="--", lw=0.8)
    ax.set_xticks(x, [m.upper() for m in METRICS])
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("rate (bar: mean over seeds, error: std, dots: seeds)")
    if title:
        ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.08))
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


MARS_CURVE_KEYS = ("loss", "recon", "kl", "dyn", "val_recon")
"""The MARS log's keys (MarsPolicy.forward's info, ``val_`` from the held-out episodes) that
``mars_learning_curves.png`` plots."""


def plot_learning_curves(
    runs: dict[str, list[str]],
    keys: list[str],
    path: Path,
    title: str,
    labels: dict[str, str] | None = None,
) -> None:
    """One panel per log key; one line per method (mean over seeds, band = min..max), named
    by ``labels`` (the run's labels, which name its settings) or :func:`label`."""
    labels = labels or {}
    plt = _plt()
    fig, axes = plt.subplots(1, len(keys), figsize=(4.2 * len(keys), 3.6))
    axes = np.atleast_1d(axes)
    for method, folders in runs.items():
        logs = [train_log(f) for f in folders]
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
            name = labels.get(method, label(method))
            line = ax.plot(steps, vals.mean(0), label=name, lw=1.2)[0]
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


def plot_paths(replays: dict[str, str], path: Path, labels: dict[str, str] | None = None) -> None:
    """Top (x-y) and side (x-z) views of round 0's hand paths, one column per method (titled
    by ``labels``, else :func:`label`)."""
    labels = labels or {}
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
        axes[0, j].set_title(labels.get(method, label(method)), fontsize=7, wrap=True)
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


STUDY_COLOURS = {"oracle": "tab:grey", "mars_td3bc": "tab:blue", "multistep_td3bc": "tab:orange"}


def plot_interval_study(study: dict[str, dict], path: Path, labels: dict | None = None) -> None:
    """The interval study (App. C.5): GSR (solid) and DR (dashed) against the interval's
    length, one panel per kind (fixed every c waypoints, random U{1..c}), one colour per row."""
    labels = labels or {}
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for ax, kind in zip(axes, ("fixed", "random"), strict=True):
        for method, points in study.items():
            xs = sorted(int(k[len(kind) :]) for k in points if k.rstrip("0123456789") == kind)
            if not xs:
                continue
            colour = STUDY_COLOURS.get(method)
            name = labels.get(method, label(method))
            for metric, ls in (("gsr", "-"), ("dr", "--")):
                ys = [points[f"{kind}{x}"][metric] for x in xs]
                ax.plot(xs, ys, ls, marker="o", ms=4, color=colour,
                        label=f"{name} {metric.upper()}")  # fmt: skip
        ax.set_title("fixed: every c waypoints" if kind == "fixed" else "random: U{1..c}")
        ax.set_xlabel("c (waypoints)")
        ax.set_xticks([4, 8, 12, 16])
        ax.set_ylim(0, 1.05)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("rate (first training seed)")
    axes[1].legend(fontsize=6, loc="lower right")
    fig.suptitle("interval study: GSR (solid), DR (dashed)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_latent_study(points: dict[str, dict], path: Path, interval: str = "") -> None:
    """The latent-dimension study (App. C.6): MARS-TD3-BC's GSR, DR and MSR against the size
    of MARS's latent space."""
    plt = _plt()
    dims = sorted(points, key=int)
    fig, ax = plt.subplots(figsize=(5, 3.6))
    for metric, marker in (("gsr", "o"), ("dr", "s"), ("msr", "^")):
        ax.plot([int(d) for d in dims], [points[d][metric] for d in dims], marker=marker,
                label=metric.upper())  # fmt: skip
    ax.set_xscale("log", base=2)
    ax.set_xticks([int(d) for d in dims], dims)
    ax.set_ylim(0, 1.05)
    ax.set_xlabel("MARS latent dimension")
    ax.set_ylabel("rate (first training seed)")
    ax.set_title(f"latent-dimension study, MARS-TD3-BC{', ' + interval if interval else ''}",
                 fontsize=9)  # fmt: skip
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
