"""The console scripts' one entry: draccus parsing of ``--section.field=value`` flags into a
config dataclass, and bad input reported as one line and a non-zero exit."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import TypeVar

import draccus

from grasp_mars.io import UserError, catch_interrupts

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
    except Exception as e:  # draccus decoding errors, a --config_path file's YAML errors
        print(f"{prog}: error: {_parse_error(e)}", file=sys.stderr)
        return 2
    catch_interrupts()
    try:
        fn(cfg)
    except (UserError, ValueError, OSError) as e:  # OSError: a read-only or full disk, ...
        print(f"{prog}: error: {str(e).splitlines()[0] if str(e) else type(e).__name__}",
              file=sys.stderr)  # fmt: skip
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    return 0


def _parse_error(e: Exception) -> str:
    """One line: where and why a YAML file is malformed, else the error's last line."""
    mark, problem = getattr(e, "problem_mark", None), getattr(e, "problem", None)
    if mark is not None and problem:
        return f"{mark.name}, line {mark.line + 1}: {problem}"
    return str(e).splitlines()[-1] if str(e) else type(e).__name__
