"""Files and errors shared by the library and the console scripts: the user-facing error type,
JSON that names its file when it is bad, output folders that are never overwritten, versions.

Imports nothing of grasp_mars: every layer may use it.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import signal
import socket
import sys
import threading
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path


class UserError(ValueError):
    """Bad input: reported by the console scripts as one line and a non-zero exit."""


_INTERRUPTED = threading.Event()


def catch_interrupts() -> None:
    """Make Ctrl-C (SIGINT) also set a flag that :func:`check_interrupted` reads, besides
    raising KeyboardInterrupt as Python's own handler does: a KeyboardInterrupt raised where a
    library swallows it (a finalizer, a callback) then still stops the run at the next check.
    Main thread only, and only over Python's default handler."""
    if threading.current_thread() is not threading.main_thread():
        return
    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        return

    def handler(signum, frame):
        _INTERRUPTED.set()
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, handler)


def check_interrupted() -> None:
    """Raise KeyboardInterrupt if Ctrl-C came since :func:`catch_interrupts`."""
    if _INTERRUPTED.is_set():
        raise KeyboardInterrupt


def first_line(e: BaseException, limit: int = 160) -> str:
    """An exception's first message line (or its type's name), cut to ``limit`` characters:
    what a one-line error can quote of a library's multi-line message."""
    text = str(e).strip()
    return (text.splitlines()[0] if text else type(e).__name__)[:limit]


def read_json(path: str | os.PathLike, what: str = "") -> dict | list:
    """The JSON in ``path``; a missing or unreadable file, or one that is not JSON, is a
    :class:`UserError` naming the file (``what`` says what the file should have been)."""
    path = Path(path)
    label = f"{what} {path}" if what else str(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise UserError(f"{label} does not exist") from None
    except (OSError, UnicodeDecodeError) as e:
        raise UserError(f"{label} cannot be read ({type(e).__name__})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise UserError(f"{label} is not valid JSON ({e})") from None


def read_json_dict(path: str | os.PathLike, what: str = "") -> dict:
    """:func:`read_json` of a file that must hold a JSON object."""
    obj = read_json(path, what)
    if not isinstance(obj, dict):
        raise UserError(f"{what + ' ' if what else ''}{path} holds a JSON {type(obj).__name__}, "
                        "not an object")  # fmt: skip
    return obj


LOCK_FILE = ".grasp_mars.lock"
"""The file in an output folder that a run holds an exclusive lock on (:func:`output_lock`)."""


@contextmanager
def output_lock(folder: str | os.PathLike):
    """Hold an exclusive lock on ``folder`` for the block (``fcntl.flock`` on its
    :data:`LOCK_FILE`, released when the process and the workers it forked end, however they
    end): a second run into the same folder is refused in one line before it touches anything,
    instead of mixing its data with this one's. The file is removed when the block ends
    without an error."""
    import fcntl

    path = Path(folder) / LOCK_FILE
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise UserError(
            f"another run is using {Path(folder)} (it holds {LOCK_FILE}); wait for it to end "
            "or choose another folder"
        ) from None
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{socket.gethostname()} {os.getpid()}\n".encode())
        yield path
        path.unlink(missing_ok=True)  # a finished run leaves its folder as it made it
    finally:
        os.close(fd)


def write_json(path: Path, obj) -> None:
    """Write ``obj`` as JSON atomically (a temporary file beside it, then a rename): a full disk
    or a kill leaves the old file or none, never a truncated one."""
    write_text_atomic(Path(path), json.dumps(obj, indent=2, default=float) + "\n")


def write_text_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def finite_json(obj) -> str:
    """``obj`` as one line of strict JSON (ValueError on NaN or infinity, which ``json``
    would otherwise write as the bare, invalid tokens ``NaN`` / ``Infinity``)."""
    return json.dumps(obj, allow_nan=False)


def non_finite(row: dict) -> str | None:
    """The first key of ``row`` whose value is a non-finite float, else None."""
    for k, v in row.items():
        if isinstance(v, float) and not math.isfinite(v):
            return k
    return None


def flat(d: dict, prefix: str = "") -> dict:
    """``{"policy": {"alpha": 2.5}}`` -> ``{"policy.alpha": 2.5}`` (flag names)."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict) and v:
            out |= flat(v, f"{prefix}{k}.")
        else:
            out[f"{prefix}{k}"] = v
    return out


def config_diff(saved: dict, now: dict, free: tuple[str, ...]) -> list[str]:
    """Flags (``section.field``) whose values differ, ignoring ``free`` top-level fields."""
    a = {k: v for k, v in flat(saved).items() if k.split(".")[0] not in free}
    b = {k: v for k, v in flat(now).items() if k.split(".")[0] not in free}
    return sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))


def check_free_space(out: Path, need_bytes: float, what: str, advice: str) -> None:
    """Refuse, before anything is made, a run whose output (``what``, at least ``need_bytes``)
    cannot fit on the disk of ``out`` (its nearest existing parent)."""
    import shutil

    out = Path(out).expanduser().resolve()
    parent = next(p for p in (out, *out.parents) if p.exists())
    free = shutil.disk_usage(parent).free
    if need_bytes > free:
        raise UserError(
            f"{what} need at least {_size(need_bytes)} on disk, {parent} has {_size(free)} "
            f"free; {advice}"
        )


def _size(n: float) -> str:
    return f"{n / 1e9:.1f} GB" if n >= 1e9 else f"{n / 1e6:.1f} MB"


def prepare_output_dir(path: str | os.PathLike) -> Path:
    """Create ``path``; refuse one that exists and is not empty (never overwrite results)."""
    out = Path(path).expanduser().resolve()
    refuse_existing(out)
    out.mkdir(parents=True, exist_ok=True)
    return out


def refuse_existing(out: Path) -> None:
    """FileExistsError if ``out`` exists and is not an empty folder."""
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise FileExistsError(
            f"output_dir {out} already exists and is not empty; "
            "choose another or remove it yourself"
        )


def config_to_dict(cfg) -> dict:
    return dataclasses.asdict(cfg)


DISTRIBUTION = "lerobot_policy_grasp_mars"
"""The project's distribution name: what lerobot discovers its plugins by (grasp_mars's code is
the ``grasp_mars`` package)."""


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
            out[pkg] = metadata.version(DISTRIBUTION if pkg == "grasp_mars" else pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def markdown_table(header: list[str], rows: list[list]) -> str:
    def fmt(x):
        return f"{x:.3f}" if isinstance(x, float) else str(x)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(x) for x in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"
