"""The console scripts' one entry: draccus parsing of ``--section.field=value`` flags into a
config dataclass, and bad input reported as one line and a non-zero exit."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import TypeVar

import draccus

from grasp_mars.io import UserError

T = TypeVar("T")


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
        print(f"{prog}: error: {str(e).splitlines()[0] if str(e) else type(e).__name__}",
              file=sys.stderr)  # fmt: skip
        return 2
    return 0
