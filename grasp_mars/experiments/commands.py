"""The command line that reproduces a stage's folder, read from the config the folder records.

Every stage records its resolved config: ``train_config.json`` (``grasp-mars-train``,
``grasp-mars-train-encoder``), ``generate_config.json``, the ``config`` of ``eval_info.json``,
``probe.json``, ``mars_analysis.json`` and ``grasp_mars_export.json``
(``grasp-mars-export-lerobot``), and an encoded dataset's ``meta/grasp_mars_encoder.json``
(the encoder and the source dataset it was made from); a lerobot-train folder of the
lerobot baselines records its command line itself. The
report quotes those records as ``grasp-mars-... --section.field=value`` lines holding the flags
whose recorded value differs from the command's default, so it shows what each stage ran, not
what the pipeline's code claims to run; :func:`parse` reads such a line back into the config
(tests/test_experiments_commands.py: the round trip gives the recorded config).
"""

from __future__ import annotations

import functools
import json
import re
import shlex
from pathlib import Path

import draccus

from grasp_mars.analysis.encoder_probe import ProbeEncoderConfig
from grasp_mars.analysis.mars_analysis import AnalyzeMarsConfig
from grasp_mars.apps.encode import EncodeConfig
from grasp_mars.apps.evaluate import EvalConfig
from grasp_mars.apps.export_lerobot import EXPORT_FILE, ExportConfig
from grasp_mars.apps.generate import GenerateConfig
from grasp_mars.data.writer import CONFIG_FILE as GENERATE_CONFIG
from grasp_mars.io import UserError, flat, read_json_dict
from grasp_mars.perception.encoded import ENCODER_META
from grasp_mars.policies.factory import register_configs
from grasp_mars.training.encoder import TrainEncoderConfig
from grasp_mars.training.loop import CONFIG_FILE as TRAIN_CONFIG
from grasp_mars.training.train import TrainConfig

COMMANDS: dict[str, type] = {
    "grasp-mars-generate": GenerateConfig,
    "grasp-mars-train-encoder": TrainEncoderConfig,
    "grasp-mars-encode": EncodeConfig,
    "grasp-mars-probe-encoder": ProbeEncoderConfig,
    "grasp-mars-train": TrainConfig,
    "grasp-mars-analyze-mars": AnalyzeMarsConfig,
    "grasp-mars-eval": EvalConfig,
    "grasp-mars-export-lerobot": ExportConfig,
}
"""The console scripts whose folders record their config, and the config each parses."""

NOT_QUOTED = ("resume",)
"""Recorded fields a quoted command leaves out: how a run was continued, not what it computes
(a stage is recorded when it starts, and a cached stage resumes with the same flags)."""

_SAFE = re.compile(r"^[\w@%+=:,./\[\]{}-]*$")
_MISSING = object()


def _value(v) -> str:
    """A recorded value as draccus parses it back: lists as ``[a,b]``, true / false, null."""
    if isinstance(v, bool):
        return str(v).lower()
    if v is None:
        return "null"
    if isinstance(v, list | tuple):
        return "[" + ",".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return json.dumps(v).replace(" ", "")
    return str(v)


def _flag(k: str, v) -> str:
    token = f"--{k}={_value(v)}"
    return token if _SAFE.match(token) else shlex.quote(token)


def _encoded(cfg) -> dict:
    """``cfg`` as its command records it (JSON types, flag names)."""
    return flat(json.loads(json.dumps(draccus.encode(cfg), default=str)))


def _parse(config_cls: type, args: list[str]):
    register_configs()  # --policy.type=... must know every type
    return draccus.parse(config_class=config_cls, args=args)


@functools.lru_cache(maxsize=64)
def _defaults(config_cls: type, types: tuple[tuple[str, str], ...]) -> dict:
    """The encoded default config of ``config_cls`` with its choice sections of ``types``
    (``(dotted key, type)`` pairs), decoded without a command-line parser (draccus's reads every
    field's docstring from the source, seconds a config). Read-only; cached."""
    register_configs()  # every --policy.type
    nested: dict = {}
    for key, kind in types:
        *path, last = key.split(".")
        node = nested
        for part in path:
            node = node.setdefault(part, {})
        node[last] = kind
    return _encoded(draccus.decode(config_cls, nested))


def command_line(
    prog: str, recorded: dict, skip: tuple[str, ...] = (), config_cls: type | None = None
) -> str:
    """``prog`` with the flags that turn its default config into ``recorded`` (a config
    dict as the command records it), ``skip`` (flag names) and :data:`NOT_QUOTED` left out.
    ``config_cls``: the config ``prog`` parses (default: from :data:`COMMANDS`).

    A choice-typed section (``--policy.type=mars``) comes first, and the defaults the other
    flags are compared with are that type's."""
    config_cls = config_cls or COMMANDS[prog]
    rec = flat(recorded)
    plain = _defaults(config_cls, ())
    types = [
        k for k in rec if (k == "type" or k.endswith(".type")) and plain.get(k, _MISSING) != rec[k]
    ]
    type_flags = [_flag(k, rec[k]) for k in types]
    default = _defaults(config_cls, tuple((k, rec[k]) for k in types))
    left_out = set(types) | set(skip) | set(NOT_QUOTED)
    flags = [
        _flag(k, v) for k, v in rec.items() if k not in left_out and default.get(k, _MISSING) != v
    ]
    return " ".join([prog, *type_flags, *flags])


def parse(line: str, config_cls: type | None = None):
    """(command, config) of a quoted command line: what running it would train or evaluate
    (``config_cls`` as in :func:`command_line`)."""
    prog, *args = shlex.split(line)
    return prog, _parse(config_cls or COMMANDS[prog], args)


def _here(path: str) -> str:
    """``path`` relative to the working folder when inside it (as the other records are)."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return path


def recorded_config(folder: str | Path) -> tuple[str, dict, tuple[str, ...]]:
    """(command, recorded config, flags to leave out) of a stage folder; UserError naming the
    folder when it records none."""
    p = Path(folder)
    if (p / TRAIN_CONFIG).is_file():
        rec = read_json_dict(p / TRAIN_CONFIG, "training config")
        prog = "grasp-mars-train" if "policy" in rec else "grasp-mars-train-encoder"
        return prog, rec, ()
    if (p / GENERATE_CONFIG).is_file():
        rec = read_json_dict(p / GENERATE_CONFIG, "generation config").get("config")
        if not isinstance(rec, dict):
            raise UserError(f"{p / GENERATE_CONFIG} has no 'config'")
        # the repo id generate derives from the folder's name is the default's
        implied = rec.get("repo_id") == f"grasp_mars/{Path(str(rec.get('output_dir'))).name}"
        return "grasp-mars-generate", rec, ("repo_id",) if implied else ()
    for file, prog in (
        ("eval_info.json", "grasp-mars-eval"),
        (EXPORT_FILE, "grasp-mars-export-lerobot"),
        ("probe.json", "grasp-mars-probe-encoder"),
        ("mars_analysis.json", "grasp-mars-analyze-mars"),
    ):
        if (p / file).is_file():
            rec = read_json_dict(p / file).get("config")
            if not isinstance(rec, dict):
                raise UserError(f"{p / file} has no 'config'")
            return prog, rec, ()
    if (p / "meta" / ENCODER_META).is_file():
        meta = read_json_dict(p / "meta" / ENCODER_META, "encoder record")
        try:
            rec = {
                "dataset": {"root": _here(meta["source_dataset"])},
                "encoder": {"path": _here(meta["encoder"]["path"])},
                "output_dir": str(folder),
            }
        except (KeyError, TypeError):
            raise UserError(f"{p / 'meta' / ENCODER_META} names no source dataset") from None
        return "grasp-mars-encode", rec, ()
    raise UserError(f"{p} records no config of a grasp_mars command")


def command_of(folder: str | Path) -> str:
    """The command line that reproduces ``folder``, from the config it records (a lerobot-train
    folder of the lerobot baselines records its command line itself)."""
    from grasp_mars.experiments.lerobot_stages import training_record

    lerobot = training_record(folder)
    if lerobot is not None:
        return lerobot["command"]
    prog, rec, skip = recorded_config(folder)
    return command_line(prog, rec, skip)
