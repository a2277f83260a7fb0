"""Hard edges of runs that overlap or are stopped: one output folder is locked by one run, a
killed driver leaves no workers behind, Ctrl-C of an evaluation leaves nothing that blocks a
rerun. These start real processes (a few seconds each)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import SMALL, kill_9_after_the_first_round, run_generate

from grasp_mars.cli import eval as eval_cli
from grasp_mars.data.loading import read_info
from grasp_mars.io import LOCK_FILE

pytestmark = pytest.mark.integration  # real processes, started and killed

EVAL = [sys.executable, "-m", "grasp_mars.cli.eval", "--scene.num_objects=2", "--interactions=2"]


def _wait_for(cond, what: str, timeout_s: float = 120.0) -> None:
    deadline = time.time() + timeout_s
    while not cond():
        assert time.time() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def _holds_lock(folder: Path, pid: int) -> bool:
    lock = folder / LOCK_FILE
    return lock.exists() and lock.read_text().split()[-1:] == [str(pid)]


def test_a_second_evaluation_into_a_folder_in_use_is_refused(tmp_path, capsys):
    """Two grasp-mars-eval on one --output_dir: the second is refused in one line while the
    first runs, and the first's result is whole."""
    out = tmp_path / "ev"
    first = subprocess.Popen([*EVAL, "--rounds=3", f"--output_dir={out}"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    _wait_for(lambda: _holds_lock(out, first.pid), "the first run's lock")
    assert eval_cli.main(["--rounds=1", f"--output_dir={out}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(out) in err[0], err
    assert first.wait() == 0
    assert len(json.loads((out / "eval_info.json").read_text())["per_round"]) == 3


def test_two_resumes_of_one_folder_cannot_both_run(tmp_path, capsys):
    """Two grasp-mars-generate --resume=true on one interrupted folder: the second is refused
    before it removes or writes anything; the first finishes the dataset, whole."""
    out = tmp_path / "gen"
    kill_9_after_the_first_round(out)
    cmd = [sys.executable, "-m", "grasp_mars.cli.generate", f"--output_dir={out}", *SMALL]
    first = subprocess.Popen([*cmd, "--rounds=3", "--resume=true"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    _wait_for(lambda: _holds_lock(out, first.pid), "the first resume's lock")
    assert run_generate(out, "--rounds=3", "--resume=true") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "another run is using" in err[-1], err
    assert first.wait() == 0
    info = read_info(out)
    assert info["total_episodes"] == 3 and info["total_frames"] > 3 * 2


def _children(pid: int) -> list[int]:
    kids = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(c) for c in kids.read_text().split()] if kids.exists() else []


def _alive(pid: int) -> bool:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "\nState:\tZ" not in status  # a zombie has died


def test_workers_die_with_a_killed_driver(tmp_path):
    """SIGKILL of grasp-mars-eval --workers=2: its worker processes end too (they used to
    live on, 1.4 GB, one still writing a replay)."""
    out = tmp_path / "ev"
    driver = subprocess.Popen([*EVAL, "--rounds=6", "--workers=2", "--rerun=true",
                               f"--output_dir={out}"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    _wait_for(lambda: (out / "replays").exists(), "a worker's first replay")
    workers = [c for c in _children(driver.pid) if _alive(c)]
    assert len(workers) >= 2, workers
    driver.send_signal(signal.SIGKILL)
    driver.wait()
    _wait_for(lambda: not any(_alive(w) for w in workers), "the workers to end", 20.0)


def test_ctrl_c_of_an_evaluation_leaves_nothing_behind(tmp_path):
    """SIGINT mid-evaluation: one line, exit 130, no traceback, and the unfinished folder (its
    replays) removed, so the same command runs again."""
    out = tmp_path / "ev"
    cmd = [*EVAL, "--rounds=30", "--rerun=true", f"--output_dir={out}"]  # far from done

    # SIGINT as a terminal sends it, even when this suite runs in the background (where a
    # shell starts children with SIGINT ignored, and Python then keeps ignoring it)
    def default_sigint() -> None:
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=default_sigint)  # fmt: skip
    _wait_for(lambda: (out / "replays").exists() and any((out / "replays").iterdir()),
              "the first replay")  # fmt: skip
    proc.send_signal(signal.SIGINT)
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err
    assert not out.exists()
    assert os.path.isdir(tmp_path)


def test_a_local_worker_killed_mid_run_is_one_line_and_resumable(tmp_path):
    """SIGKILL of one of grasp-mars-generate's local workers: one line that says --resume=true
    continues (it was a BrokenProcessPool traceback), and the resume completes the dataset."""
    out = tmp_path / "gen"
    cmd = [sys.executable, "-m", "grasp_mars.cli.generate", f"--output_dir={out}", *SMALL]
    cmd += ["--rounds=6", "--workers=2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    _wait_for(lambda: len([c for c in _children(proc.pid) if _alive(c)]) >= 2, "two workers")
    os.kill(_children(proc.pid)[0], signal.SIGKILL)
    err = proc.communicate(timeout=120)[1].strip().splitlines()
    assert proc.returncode == 2, err
    assert "Traceback" not in "\n".join(err)
    assert "worker process died" in err[-1] and "--resume=true" in err[-1], err[-1]
    assert run_generate(out, "--rounds=6", "--workers=2", "--resume=true") == 0
    assert read_info(out)["total_episodes"] == 6


def test_a_swallowed_ctrl_c_still_stops_the_next_round():
    """A KeyboardInterrupt that a library swallows (raised in a finalizer, say) leaves the flag
    that the round loop checks before every observation."""
    import grasp_mars.io as gio

    previous = signal.getsignal(signal.SIGINT)
    try:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        gio.catch_interrupts()
        with pytest.raises(KeyboardInterrupt):  # raised as Python's own handler does ...
            signal.raise_signal(signal.SIGINT)
        # ... and, had a library swallowed it, raised again at the next check
        with pytest.raises(KeyboardInterrupt):
            gio.check_interrupted()
    finally:
        gio._INTERRUPTED.clear()
        signal.signal(signal.SIGINT, previous)
