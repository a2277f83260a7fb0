"""The report's diagnostics reject NaN: ``diagnostics.auc`` on NaN scores or labels, and
``diagnostics.policy_diagnostics`` when a held-out state is NaN (its critic's Q becomes NaN)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from grasp_mars.analysis import diagnostics


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_auc_rejects_non_finite_scores(bad):
    """A NaN or infinite score raises ValueError (rankdata would give all-NaN ranks)."""
    scores = np.array([0.1, bad, 0.8, 0.9])
    with pytest.raises(ValueError, match="NaN"):
        diagnostics.auc(scores, np.array([0, 0, 1, 1]))


def test_auc_rejects_nan_scores_even_with_one_class():
    """NaN scores raise even where an empty class would otherwise give NaN."""
    with pytest.raises(ValueError, match="NaN"):
        diagnostics.auc(np.array([np.nan, 0.2]), np.array([1, 1]))


def test_auc_rejects_nan_labels_and_mismatched_lengths():
    """NaN labels (which bool() would call positive) and length mismatches raise."""
    with pytest.raises(ValueError, match="NaN"):
        diagnostics.auc(np.array([0.1, 0.2, 0.3]), np.array([0.0, np.nan, 1.0]))
    with pytest.raises(ValueError):
        diagnostics.auc(np.array([0.1, 0.2, 0.3]), np.array([0, 1]))


def test_auc_finite_contract_unchanged():
    """Finite inputs: same answers as before (ties half, empty class NaN, bool labels)."""
    assert diagnostics.auc(np.array([0.1, 0.3, 0.2, 0.9]), np.array([0, 0, 1, 1])) == 0.75
    assert diagnostics.auc([0.5, 0.5], [True, False]) == 0.5
    assert diagnostics.auc(np.array([0.1, 0.2, 0.8]), np.array([0.0, 0.0, 1.0])) == 1.0
    assert np.isnan(diagnostics.auc(np.array([0.1, 0.2]), np.array([0, 0])))


def _nan_state_copy(src: Path, dst: Path, frames: list[int]) -> None:
    """Copy of dataset ``src`` with ``observation.environment_state`` NaN at global ``frames``."""
    shutil.copytree(src, dst)
    for f in sorted((dst / "data").rglob("*.parquet")):
        t = pq.read_table(f)
        idx = np.asarray(t.column("index").to_pylist())
        hit = np.isin(idx, frames)
        if not hit.any():
            continue
        col = t.column("observation.environment_state")
        rows = col.to_pylist()
        for i in np.flatnonzero(hit):
            rows[i] = [float("nan")] * len(rows[i])
        pos = t.schema.get_field_index("observation.environment_state")
        t = t.set_column(pos, t.schema.field(pos), pa.array(rows, type=col.type))
        pq.write_table(t, f)


def test_policy_diagnostics_rejects_nan_states(encoded_reference, tmp_path):
    """A NaN held-out state makes policy_diagnostics raise ValueError instead of NaN AUCs."""
    from grasp_mars.cli import train as train_cli
    from grasp_mars.data.chunks import load_chunks

    pol = tmp_path / "ms"
    args = [
        "--policy.type=multistep_td3bc",
        f"--dataset.root={encoded_reference}",
        "--policy.hidden_dims=[16,16]",
        "--batch_size=8",
        "--log_every=5",
        "--save_every=0",
        "--steps=4",
        f"--output_dir={pol}",
    ]
    assert train_cli.main(args) == 0
    clean = diagnostics.policy_diagnostics(pol, encoded_reference)
    assert np.isnan(clean["critic_auc"]) or 0.0 <= clean["critic_auc"] <= 1.0
    chunks, _ = load_chunks(encoded_reference)
    _, val = chunks.split_by_episode(0.1)  # the policy's held-out episodes (default fraction)
    assert clean["held_out_interactions"] == len(val)
    bad = tmp_path / "nan_data"
    _nan_state_copy(Path(encoded_reference), bad, [int(chunks.start[val[0]])])
    with pytest.raises(ValueError, match="NaN"):
        diagnostics.policy_diagnostics(pol, bad)
