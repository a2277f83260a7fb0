"""The pipeline's cached evaluation stage: reused for the same settings, rerun when the metric
definitions change."""

from pathlib import Path

from grasp_mars.experiments import stages
from grasp_mars.policies.factory import PolicySpec


def _fake_evaluate(calls: list):
    def evaluate(cfg):
        out = Path(cfg.output_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / "eval_table.md").write_text("| policy |\n")
        calls.append(out.name)
        return {}

    return evaluate


def test_an_evaluation_is_cached_until_the_metrics_change(tmp_path, monkeypatch):
    calls: list[str] = []
    monkeypatch.setattr(stages, "evaluate", _fake_evaluate(calls))
    spec = PolicySpec(type="oracle")
    first = stages.eval_stage(tmp_path, "oracle", spec, "oracle", 2, 0, False)
    again = stages.eval_stage(tmp_path, "oracle", spec, "oracle", 2, 0, False)
    assert again == first and calls == [first.name]  # the second call reads the cache
    monkeypatch.setattr(stages, "METRICS_VERSION", stages.METRICS_VERSION + 1)
    bumped = stages.eval_stage(tmp_path, "oracle", spec, "oracle", 2, 0, False)
    assert bumped != first and calls == [first.name, bumped.name]
    other_seed = stages.eval_stage(tmp_path, "oracle", spec, "oracle", 2, 1, False)
    assert other_seed not in (first, bumped)
