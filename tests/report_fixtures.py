"""Fixtures shared by the report's tests: fake evaluations, summaries and runs."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import draccus

from grasp_mars.analysis.encoder_probe import ProbeEncoderConfig
from grasp_mars.analysis.mars_analysis import AnalyzeMarsConfig, PolicyPath
from grasp_mars.apps.evaluate import EvalConfig
from grasp_mars.apps.generate import GenerateConfig
from grasp_mars.data.loading import DatasetSpec
from grasp_mars.experiments import aggregate
from grasp_mars.experiments.reproduce import ReproduceConfig
from grasp_mars.experiments.stages import Runs, policy_config
from grasp_mars.io import config_to_dict, write_json
from grasp_mars.perception.encoded import EncoderPath
from grasp_mars.policies.factory import PolicySpec
from grasp_mars.training.encoder import TrainEncoderConfig
from grasp_mars.training.train import TrainConfig


def _eval(tmp_path, name: str, gsr: float, dr: float, msr: float):
    d = tmp_path / name
    d.mkdir(parents=True)
    agg = {
        "gsr": gsr,
        "dr": dr,
        "msr": msr,
        "rounds": 15,
        "mean_jerk_m_s3": 30.0,
        "time_per_object_s": 7.0,
        "eval_s": 60.0,
    }
    (d / "eval_info.json").write_text(json.dumps({"aggregated": agg, "per_round": []}))
    return str(d)


CFG = ReproduceConfig(seeds=[0, 1, 2], dataset_rounds=12, alpha=10.0)
CONFIG = asdict(CFG)  # as the report records it
SCRIPTED = ("oracle", "random", "random_data")


def _methods(tmp_path, rows: dict[str, list[tuple[float, float, float]]]) -> dict:
    """Aggregated methods of made-up evaluations: per method, one (GSR, DR, MSR) per training
    seed (the scripted policies, and their _packed rows, one with seed None)."""
    evals = []
    for method, per_seed in rows.items():
        scripted = method.removesuffix(aggregate.PACKED) in SCRIPTED
        for s, (g, d, m) in enumerate(per_seed):
            folder = _eval(tmp_path, f"{method}_{s}", g, d, m)
            seed, policy = (None, None) if scripted else (s, f"p_{method}_{s}")
            evals.append({"method": method, "seed": seed, "dir": policy, "eval": folder})
    return aggregate.aggregate_methods(evals, CONFIG)


def _same(v: tuple[float, float, float], n: int = 3) -> list[tuple[float, float, float]]:
    return [v] * n


def _conditions(goal: dict) -> dict[str, dict]:
    return {c["key"]: c for c in goal["conditions"]}


DIAG = {
    "held_out_interactions": 42,
    "critic_auc": 0.612,
    "critic_advantage_auc": 0.534,
    "grasp_point_error_cm": 4.81,
    "grasp_point_error_constant_cm": 4.93,
    "nearest_object_xy_cm": {"policy": 4.8, "recorded": 1.7, "constant": 4.9, "prior_samples": 3.3},
    "actor_saturated": 0.125,
    "bc_target_clipped": 0.031,
    "decoder_state_sensitivity_cm": 0.4,
    "gates": {
        "critic_auc": 0.612,
        "critic_auc_near_object": 0.55,
        "near_object_interactions": 30,
        "policy_within_1_5cm": 0.92,
        "candidates_within_1_5cm": 0.35,
        "candidate_ranking_auc": 0.86,
    },
    "candidates_ranked": 64,
}
SKIPPED = "auc: 3 of 10 scores are NaN or infinite"


def _section(text: str, title: str) -> str:
    """The text of REPORT.md's section ``## title...`` (up to the next section)."""
    start = text.index(f"\n## {title}")
    end = text.find("\n## ", start + 1)
    return text[start : end if end > 0 else None]


def _row(text: str, first_cell: str, section: str = "Results") -> list[str]:
    """The cells of the table row whose first cell is ``first_cell``, in ``section``."""
    lines = _section(text, section).splitlines()
    rows = [ln for ln in lines if ln.startswith(f"| {first_cell} |")]
    assert len(rows) == 1, (first_cell, rows)
    return [c.strip() for c in rows[0].strip("|").split("|")]


HEADLINE = aggregate.label("mars_td3bc", CONFIG)
MULTISTEP = aggregate.label("multistep_td3bc", CONFIG)


def _summary(tmp_path, mars: list[float], baseline: list[float]) -> dict:
    """A summary.json of a made-up run: the headline and multistep TD3-BC at the given GSR
    (= DR = MSR) per seed, the headline's actor alone and the paper row below them, the oracle,
    the random policies, and the packed layout's rows."""
    rows = {
        "mars_td3bc": [(v, v, v) for v in mars],
        "mars_td3bc_actor": _same((0.40, 0.40, 0.60)),
        "mars_td3bc_paper": _same((0.24, 0.25, 0.65)),
        "multistep_td3bc": [(v, v, v) for v in baseline],
        "oracle": [(1.0, 1.0, 0.70)],
        "random_data": [(0.55, 0.55, 0.50)],
        "random": [(0.76, 0.76, 0.50)],
        "mars_td3bc_packed": [(v - 0.1, v - 0.1, v) for v in mars],
        "oracle_packed": [(0.97, 0.97, 0.70)],
    }
    methods = _methods(tmp_path, rows)
    keep = ("label", "seeds", "gsr", "dr", "msr", "mean_jerk_m_s3", "time_per_object_s", "rounds")
    return {
        "methods": {m: {k: r[k] for k in keep} for m, r in methods.items()},
        "goal": aggregate.goal_check(methods),
        "ablation": {
            "mars": {
                "recon_error_cm": aggregate.mean_std([1.25, 1.35]),
                "latent_delta_spearman": aggregate.mean_std([0.2, 0.1]),
            }
        },
        "dataset": {
            "rounds": 12,
            "frames": 1234,
            "attempts": 72,
            "successes": 50,
            "gsr": 0.694,
            "mb": 3.0,
            "generate_wall_s": 120.0,
        },
        "encoder_probe": {},
        "diagnostics_first_seed": {"mars_td3bc": DIAG},
        "diagnostics_skipped": {"multistep_td3bc": SKIPPED},
        "pretrained_mb": {"skipped": "25.0 MB > 20.0 MB"},
        "replays": {},
        "config": CONFIG,
        "commands": {
            "reproduce": "grasp-mars-reproduce --dataset_rounds=12 --alpha=10.0",
            "stages": [
                {"seed": None, "stage": "dataset", "command": "grasp-mars-generate --rounds=12"},
                {"seed": 0, "stage": "mars_td3bc", "command": "grasp-mars-train --seed=0"},
                {"seed": 1, "stage": "mars_td3bc", "command": "grasp-mars-train --seed=1"},
                {"seed": 2, "stage": "mars_td3bc", "command": "grasp-mars-train --seed=2"},
            ],
        },
        "wall_s": {"dataset": 60.0, "evaluate": 90.0},
        "hardware": {
            "cpu": "a CPU",
            "cpu_count": 2,
            "memory_gb": 8.0,
            "gpu": "none",
            "platform": "x",
        },
        "versions": {"torch": "2.10.0"},
    }


def _train_record(cfg) -> dict:
    """What grasp_mars.training.loop.run writes to train_config.json."""
    return json.loads(json.dumps(draccus.encode(cfg), default=str))


def _log(folder: Path, keys: tuple[str, ...]) -> None:
    rows = [{"step": s, **{k: 1.0 / s for k in keys}} for s in (10, 20, 30)]
    (folder / "train_log.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))


def lerobot_stages_mod():
    from grasp_mars.experiments import lerobot_stages

    return lerobot_stages


def _fake_run(root: Path) -> tuple[ReproduceConfig, Runs]:
    """The folders of a 2-seed run (MARS, MARS-TD3-BC with its actor-alone and packed rows,
    multistep TD3-BC, the oracle and the random policies on both layouts), each with the
    record its command writes, and made-up results."""
    cfg = ReproduceConfig(
        output_dir=str(root),
        results_dir=str(root / "results"),
        dataset_rounds=12,
        seeds=[0, 1],
        variants=["mars"],
        baselines=["multistep_td3bc"],
        random_rows=True,
        lerobot_baselines=["act_successes"],
        candidates=8,
        refine_iters=2,
        rounds=2,
        mars_steps=30,
        td3bc_steps=40,
        alpha=10.0,
    )
    data, enc, encoded, probe = (root / n for n in ("dataset_d", "encoder_e", "encoded_x", "pr"))
    for d in (data, enc, encoded / "meta", probe):
        d.mkdir(parents=True)
    gen = GenerateConfig(output_dir=str(data), rounds=12, workers=2)
    gen.policy.random.pick = "depth"
    write_json(data / "generate_config.json", {"config": config_to_dict(gen)})
    stats = {"rounds": 12, "frames": 1152, "attempts": 72, "successes": 50, "gsr": 50 / 72}
    stats |= {"bytes": 3e6, "wall_s_this_run": 40.0}
    write_json(data / "generate_stats.json", {"stats": stats})
    tenc = TrainEncoderConfig(dataset=DatasetSpec(root=str(data)), output_dir=str(enc), steps=25)
    write_json(enc / "train_config.json", _train_record(tenc))
    (enc / "model.safetensors").write_bytes(b"0" * 100)
    meta = {"encoder": {"path": str(enc)}, "source_dataset": str(data)}
    write_json(encoded / "meta" / "grasp_mars_encoder.json", meta)
    pcfg = ProbeEncoderConfig(
        dataset=DatasetSpec(root=str(data)),
        encoder=EncoderPath(path=str(enc)),
        output_dir=str(probe),
        frames="all",
        test_fraction=0.25,
    )
    probe_rec = {"trained_xy_error_m": 0.02, "random_xy_error_m": 0.05, "config": asdict(pcfg)}
    write_json(probe / "probe.json", probe_rec)
    (probe / "probe_table.md").write_text("| probe | xy error |\n|---|---|\n| trained | 2 cm |\n")
    runs = Runs(data, enc, encoded, probe)

    def evaluate(
        method: str, seed, spec: PolicySpec, gsr: float, layout: str = "pile", tag: str = ""
    ) -> None:
        out = root / f"eval_{method}_{seed}{tag}"
        out.mkdir()
        ecfg = EvalConfig(policy=spec, rounds=2, output_dir=str(out))
        ecfg.scene.layout = layout
        agg = {"gsr": gsr, "dr": gsr, "msr": 0.6, "rounds": 2, "eval_s": 10.0}
        info = {"aggregated": agg, "per_round": [], "config": config_to_dict(ecfg)}
        write_json(out / "eval_info.json", info | {"versions": {"torch": "2.10.0"}})
        runs.evals.append({"method": method, "seed": seed, "dir": spec.path, "eval": str(out)})

    mixed = PolicySpec(type="random")
    mixed.random.pick, mixed.random.pick_jitter_m = cfg.pick, cfg.pick_jitter_m
    for layout, suffix in (("pile", ""), ("packed", "_packed")):
        evaluate(f"oracle{suffix}", None, PolicySpec(type="oracle"), 0.93, layout)
        evaluate(f"random{suffix}", None, PolicySpec(type="random"), 0.76, layout)
        evaluate(f"random_data{suffix}", None, mixed, 0.55, layout)
    for seed, (g_mars, g_multi) in enumerate([(0.30, 0.0), (0.20, 0.1)]):
        m, a = root / f"mars_mars_{seed}", root / f"analysis_mars_{seed}"
        m.mkdir()
        a.mkdir()
        tm = TrainConfig(
            dataset=DatasetSpec(root=str(encoded)),
            policy=policy_config("mars"),
            steps=30,
            seed=seed,
            output_dir=str(m),
        )
        write_json(m / "train_config.json", _train_record(tm))
        _log(m, ("loss", "recon", "kl", "dyn", "val_recon"))
        acfg = AnalyzeMarsConfig(
            policy=PolicyPath(path=str(m)),
            dataset=DatasetSpec(root=str(encoded)),
            output_dir=str(a),
        )
        analysis = {"recon_error_cm": 1.2 + 0.2 * seed, "latent_delta_spearman": 0.15}
        write_json(a / "mars_analysis.json", analysis | {"config": asdict(acfg)})
        (a / "tsne.png").write_bytes(b"not really a png")
        runs.mars_runs.append({"variant": "mars", "seed": seed, "dir": str(m), "analysis": str(a)})
        for kind, gsr in (("mars_td3bc", g_mars), ("multistep_td3bc", g_multi)):
            p = root / f"{kind}_{seed}"
            p.mkdir()
            extra = {"mars_path": str(m)} if kind == "mars_td3bc" else {}
            tp = TrainConfig(
                dataset=DatasetSpec(root=str(encoded)),
                policy=policy_config(kind, alpha=10.0, **extra),
                steps=40,
                seed=seed,
                output_dir=str(p),
            )
            write_json(p / "train_config.json", _train_record(tp))
            _log(p, ("q_mean", "critic_loss", "bc_loss"))
            if kind != "mars_td3bc":
                evaluate(kind, seed, PolicySpec(path=str(p)), gsr)
                continue
            (p / "mars").mkdir()
            (p / "mars" / "model.safetensors").write_bytes(b"1" * 100)
            write_json(p / "config.json", {"type": "mars_td3bc", "candidates": 0})
            select = PolicySpec(path=str(p), candidates=8, refine_iters=2)
            evaluate(kind, seed, select, gsr)
            actor = PolicySpec(path=str(p), candidates=0, refine_iters=0)
            evaluate("mars_td3bc_actor", seed, actor, gsr / 2)
            evaluate("mars_td3bc_packed", seed, select, gsr - 0.1, "packed")
            summary = {"steps": 40, "config": {"batch_size": 128}, "transition": "interaction"}
            summary |= {"transitions_train": 60, "final": {"wall_s": 90.0 + 30 * seed}}
            summary["config"]["policy"] = {"mars_path": str(m)}
            write_json(p / "train_summary.json", summary)
            write_json(m / "train_summary.json", {"steps": 30, "final": {"wall_s": 12.0}})
    # the headline's first seed trained by lerobot-train, on seed 0's scenes
    lt = root / "mars_td3bc_lerobot_0"
    (lt / lerobot_stages_mod().PRETRAINED).mkdir(parents=True)
    record = {"command": "lerobot-train --policy.type=mars_td3bc --steps=40", "episodes":
              "plan chunks", "dataset_episodes": 96, "steps": 40, "batch_size": 128,
              "epochs": 53.3, "parameters": 600_000, "wall_s": 240.0}  # fmt: skip
    write_json(lt / lerobot_stages_mod().RECORD, record)
    lt_spec = PolicySpec(path=str(lt / lerobot_stages_mod().PRETRAINED), candidates=8)
    evaluate("mars_td3bc_lerobot", 0, lt_spec, 0.28)
    # lerobot's ACT on the successes: one training seed, evaluated on both seeds' scenes
    from grasp_mars.apps.export_lerobot import ExportConfig
    from grasp_mars.experiments import lerobot_stages

    export = root / "lerobot_successes_x"
    export.mkdir()
    ecfg = ExportConfig(dataset=DatasetSpec(root=str(data)), output_dir=str(export))
    ecfg.episodes = "successes"
    stats = {"episodes": 50, "frames": 800, "selection": "successes"}
    write_json(export / "grasp_mars_export.json", {"config": asdict(ecfg), "stats": stats})
    runs.exports.append(str(export))
    act = root / "act_successes_y"
    args = lerobot_stages.train_command(export, "act", act, 20, 8, 0)
    (act / lerobot_stages.PRETRAINED).mkdir(parents=True)
    record = {"command": "lerobot-train " + " ".join(args), "episodes": "successes"}
    record |= {"dataset_episodes": 50, "steps": 20, "batch_size": 8, "epochs": 0.2}
    record |= {"parameters": 15_545_347, "wall_s": 300.0}
    write_json(act / lerobot_stages.RECORD, record)
    folder = str(act / lerobot_stages.PRETRAINED)
    for j, gsr in enumerate((0.26, 0.18)):  # a better reference than multistep TD3-BC's 0.05
        evaluate("act_successes", 0, PolicySpec(path=folder), gsr, tag=f"_scenes{j}")
    return cfg, runs


HEADLINE_8_2 = (
    "MARS-TD3-BC (grasp-map critic, gamma 0, 8 candidates + 8 map proposals + 2 refinement "
    "rounds, failure memory)"
)
