"""Which encoder made an encoded dataset's ``observation.environment_state``: the record
written beside the data by ``grasp-mars-encode`` and read back by every trainer that needs the
encoder, and the encoder folder a command names (``--encoder.path``)."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

from grasp_mars.io import UserError, read_json_dict
from grasp_mars.perception.encoder import CONFIG_FILE, WEIGHTS_FILE, DepthEncoder

ENCODER_META = "grasp_mars_encoder.json"
"""``meta/ENCODER_META`` of an encoded dataset."""


@dataclass
class EncoderPath:
    """A trained encoder folder."""

    path: str | None = None
    """Folder written by grasp-mars-train-encoder (config.json, model.safetensors,
    normalization.json)."""


def load_encoder(path: str | None) -> DepthEncoder:
    if not path:
        raise UserError("--encoder.path is required")
    return DepthEncoder.from_pretrained(path)


def encoder_identity(path: str | Path) -> dict:
    """An encoder folder's path, weights digest and config, as recorded in ENCODER_META."""
    path = Path(path).resolve()
    return {
        "path": str(path),
        "weights_sha256": hashlib.sha256((path / WEIGHTS_FILE).read_bytes()).hexdigest(),
        "config": read_json_dict(path / CONFIG_FILE, "encoder config"),
    }


def dataset_encoder(root: str | Path) -> Path:
    """The encoder folder that made the encoded dataset's ``observation.environment_state``, checked
    against the weights digest recorded when it did (a policy bundles that encoder: one changed
    since would not be the one its training states came from)."""
    meta = Path(root) / "meta" / ENCODER_META
    if not meta.is_file():
        raise UserError(
            f"dataset {root} has no meta/{ENCODER_META}; make it with grasp-mars-encode"
        )
    try:
        record = read_json_dict(meta)["encoder"]
        path = Path(record["path"])
    except (KeyError, TypeError):
        raise UserError(f"{meta} does not name an encoder (encoder.path)") from None
    if not path.is_dir():
        raise UserError(f"the encoder {path} that encoded {root} is gone")
    recorded = record.get("weights_sha256")
    now = hashlib.sha256((path / WEIGHTS_FILE).read_bytes()).hexdigest()
    if recorded != now:
        raise UserError(
            f"the encoder {path} is not the one that encoded {root} (its weights' sha256 "
            f"{now[:12]}, recorded {str(recorded)[:12]}); encode the dataset again with it"
        )
    return path
