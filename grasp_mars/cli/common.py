"""Shared plumbing of the console scripts: draccus parsing with one-line errors, output folders
that are never overwritten, JSON and markdown writing, versions."""

from __future__ import annotations

import dataclasses
import json
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import TypeVar

import draccus

T = TypeVar("T")

os.environ.setdefault("HF_HUB_OFFLINE", "1")


@dataclass
class DatasetSpec:
    """A local LeRobot dataset."""

    root: str | None = None
    """Dataset folder (required)."""


class UserError(Exception):
    """Bad input: reported as one line and a non-zero exit."""


def run_cli(
    config_cls: type[T], fn: Callable[[T], object], prog: str, argv: list[str] | None = None
) -> int:
    """Parse ``--section.field=value`` flags into ``config_cls`` and call ``fn``."""
    try:
        cfg = draccus.parse(
            config_class=config_cls, args=argv if argv is not None else sys.argv[1:]
        )
    except SystemExit as e:  # --help, or argparse's own one-line error
        return int(e.code or 0)
    except Exception as e:  # draccus decoding errors
        print(
            f"{prog}: error: {str(e).splitlines()[-1] if str(e) else type(e).__name__}",
            file=sys.stderr,
        )
        return 2
    try:
        fn(cfg)
    except (UserError, ValueError, FileExistsError, FileNotFoundError) as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2
    return 0


def prepare_output_dir(path: str | os.PathLike) -> Path:
    """Create ``path``; refuse one that exists and is not empty (never overwrite results)."""
    out = Path(path).expanduser().resolve()
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise FileExistsError(
            f"output_dir {out} already exists and is not empty; "
            "choose another or remove it yourself"
        )
    out.mkdir(parents=True, exist_ok=True)
    return out


def config_to_dict(cfg) -> dict:
    return dataclasses.asdict(cfg)


def versions() -> dict[str, str]:
    out = {"python": sys.version.split()[0]}
    for pkg in (
        "grasp_mars",
        "lerobot",
        "pybullet",
        "pytorch-kinematics",
        "ruckig",
        "torch",
        "numpy",
    ):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def write_json(path: Path, obj) -> None:
    path.write_text(json.dumps(obj, indent=2, default=float) + "\n")


def markdown_table(header: list[str], rows: list[list]) -> str:
    def fmt(x):
        return f"{x:.3f}" if isinstance(x, float) else str(x)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(x) for x in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"
