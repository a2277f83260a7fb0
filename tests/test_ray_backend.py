"""--backend=ray: the same dataset and metrics as local processes, a worker killed mid-round,
the driver killed and resumed, an unreachable cluster. On one local Ray instance (2 CPUs) that
the tests share, as a script that calls ray.init() itself would."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import SMALL, kill_9_after_the_first_round, run_generate
from test_dataset import data_table

from grasp_mars.cli import eval as eval_cli
from grasp_mars.cli import reproduce as reproduce_cli
from grasp_mars.data import writer
from grasp_mars.rollout.runner import PROBE_PREFIX

pytestmark = pytest.mark.integration  # Ray instances and killed processes

RAY = ["--backend=ray", "--workers=2"]
SHIPPED = Path(__file__).parents[1] / "results" / "pretrained" / "mars_td3bc"


def test_ray_is_imported_only_for_the_ray_backend():
    code = (
        "import sys, grasp_mars.cli.generate, grasp_mars.cli.eval, grasp_mars.cli.reproduce; "
        "from grasp_mars.apps.generate import GenerateConfig, validate; "
        "validate(GenerateConfig(output_dir='x', backend='ray')); "
        "assert 'ray' not in sys.modules, 'ray imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_an_unreachable_cluster_is_one_line_and_leaves_nothing(tmp_path, capsys):
    """First in this file, before the shared instance exists (an initialized Ray is reused)."""
    import ray

    assert not ray.is_initialized()
    out = tmp_path / "never"
    t0 = time.perf_counter()
    assert eval_cli.main(["--rounds=1", *RAY, "--ray.address=127.0.0.1:1", f"--output_dir={out}"])
    assert run_generate(out, "--rounds=1", *RAY, "--ray.address=127.0.0.1:1") != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all("cannot reach the Ray cluster at 127.0.0.1:1" in e for e in err)
    assert time.perf_counter() - t0 < 30  # not Ray's own minute of retries
    assert not out.exists()
    assert run_generate(out, "--rounds=1", *RAY, "--ray.writer=sometimes") != 0
    assert "ray.writer must be one of auto, workers, driver" in capsys.readouterr().err
    assert not out.exists()
    flags = [*RAY, "--ray.address=127.0.0.1:1", f"--output_dir={out}", f"--results_dir={out}_r"]
    assert reproduce_cli.main(flags) != 0
    assert "cannot reach the Ray cluster" in capsys.readouterr().err
    assert not out.exists() and not Path(f"{out}_r").exists()


@pytest.fixture(scope="module")
def ray_instance():
    from grasp_mars.rollout import ray_backend
    from grasp_mars.rollout.runner import RayConfig

    ray_backend.connect(RayConfig(), workers=2)
    yield
    ray_backend.shutdown()


@pytest.mark.parametrize("who", ["workers", "driver"])
def test_ray_writes_the_dataset_local_processes_write(reference, tmp_path, ray_instance, who):
    """Same digest (every column: actions, rewards, depth) as one local process; rounds written
    by the workers on the shared disk, or sent back through the object store."""
    out = tmp_path / who
    assert run_generate(out, "--rounds=3", *RAY, f"--ray.writer={who}") == 0
    assert data_table(out).equals(data_table(reference))
    assert not list(out.glob(f"{PROBE_PREFIX}*"))
    rows = json.loads((out / "generate_stats.json").read_text())["per_round"]
    assert [r["index"] for r in rows] == [0, 1, 2]


def test_more_workers_than_cpus_runs_on_those_that_start(reference, tmp_path, ray_instance):
    """3 workers on a 2-CPU instance: the third actor never gets a CPU and never a round (a
    round waiting on it would hang the run)."""
    from grasp_mars.rollout import ray_backend

    out = tmp_path / "three"
    assert run_generate(out, "--rounds=3", "--backend=ray", "--workers=3") == 0
    assert data_table(out).equals(data_table(reference))
    assert len(ray_backend._actors) == 3
    # the next 2-worker run keeps two actors, not the one that never got a CPU as well
    assert len(ray_backend.actors(2)) == 2 and len(ray_backend._actors) == 2


def _rounds(out: Path) -> list[dict]:
    rows = json.loads((out / "eval_info.json").read_text())["per_round"]
    return [{k: v for k, v in r.items() if k not in ("wall_s", "replay")} for r in rows]


@pytest.mark.parametrize("policy", ["oracle", "pretrained"])
def test_ray_evaluation_gives_the_local_metrics(tmp_path, ray_instance, policy):
    """Per-round results equal one local process; replays come back to the driver."""
    flags = ["--rounds=3", *SMALL[:2], "--seed=3"]
    if policy == "pretrained":  # candidates and CEM in torch, in a Ray worker
        flags += [f"--policy.path={SHIPPED}", "--policy.candidates=16", "--policy.refine_iters=1"]
    else:
        flags += ["--policy.type=oracle"]
    local, remote = tmp_path / "local", tmp_path / "ray"
    assert eval_cli.main([*flags, f"--output_dir={local}"]) == 0
    ray_flags = [*RAY, "--ray.writer=driver", "--rerun=true"]
    assert eval_cli.main([*flags, *ray_flags, f"--output_dir={remote}"]) == 0
    assert _rounds(remote) == _rounds(local)
    assert sum(r["attempts"] for r in _rounds(local)) > 0
    replays = sorted((remote / "replays").iterdir())
    assert [p.name for p in replays] == [f"round_{i:03d}.rrd" for i in range(3)]
    assert all(p.stat().st_size > 10_000 for p in replays)
    assert sorted(p.name for p in remote.iterdir()) == [
        "eval_info.json",
        "eval_table.md",
        "replays",
    ]


def _running_round_workers() -> list[int]:
    """Pids of Ray workers in the middle of a round (their process title names the method)."""
    pids = []
    for proc in Path("/proc").iterdir():
        try:
            if proc.name.isdigit() and b"RoundWorker.run" in (proc / "cmdline").read_bytes():
                pids.append(int(proc.name))
        except OSError:
            pass
    return pids


def _kill_one_worker_mid_round(out: Path, killed: list[int]) -> threading.Thread:
    """A thread that SIGKILLs one Ray worker in the middle of a round, once the first round is
    done, whichever it is (rounds finish out of order: waiting for round 0 could mean waiting
    until nothing runs any more). 3 rounds on 2 workers: when the first is written, another one
    is still running. The thread stops once the run's stats are written."""

    def kill() -> None:
        deadline = time.time() + 120
        while time.time() < deadline and not killed:
            if (out / "generate_stats.json").exists():
                return
            if (out / writer.ROUNDS_DIR).exists() and writer.finished_rounds(out):
                for pid in _running_round_workers()[:1]:
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)
            time.sleep(0.01)

    thread = threading.Thread(target=kill)
    thread.start()
    return thread


def test_a_worker_killed_mid_round_is_retried_and_recorded_once(reference, tmp_path, ray_instance):
    out = tmp_path / "killed_worker"
    killed: list[int] = []
    killer = _kill_one_worker_mid_round(out, killed)
    code = run_generate(out, "--rounds=3", *RAY)
    killer.join()
    assert code == 0
    assert killed, "no worker was mid-round when the first round finished"
    assert data_table(out).equals(data_table(reference))
    rows = json.loads((out / "generate_stats.json").read_text())["per_round"]
    assert [r["index"] for r in rows] == [0, 1, 2]


def test_a_round_out_of_retries_stops_the_run_and_resumes(
    reference, tmp_path, ray_instance, capsys
):
    """--ray.round_retries=0: the killed round is a one-line error; the finished rounds stay and
    --resume=true completes the same dataset."""
    out = tmp_path / "no_retries"
    killed: list[int] = []
    killer = _kill_one_worker_mid_round(out, killed)
    code = run_generate(out, "--rounds=3", *RAY, "--ray.round_retries=0")
    killer.join()
    assert killed and code != 0
    err = [e for e in capsys.readouterr().err.splitlines() if "error:" in e]
    assert len(err) == 1 and "round " in err[0] and "its Ray worker died once" in err[0]
    assert writer.finished_rounds(out) and not (out / "meta").exists()
    assert run_generate(out, "--rounds=3", "--resume=true", *RAY) == 0
    assert data_table(out).equals(data_table(reference))


def test_the_driver_killed_resumes_on_ray_to_the_same_dataset(reference, tmp_path, ray_instance):
    """SIGKILL of a driver that started its own Ray instance; --resume=true finishes it."""
    out = tmp_path / "killed_driver"
    kill_9_after_the_first_round(out, *RAY)
    assert list(out.glob(f"{PROBE_PREFIX}*"))  # left by the killed driver
    assert run_generate(out, "--rounds=3", "--resume=true", *RAY) == 0
    assert data_table(out).equals(data_table(reference))
    assert not list(out.glob(f"{PROBE_PREFIX}*"))


def test_a_round_written_twice_is_kept_once(tmp_path):
    """A retried round whose first attempt got as far as the rename keeps that shard."""
    from grasp_mars.data import features as F

    feats = F.dataset_features(8, 8)
    out = tmp_path / "run"
    (out / writer.ROUNDS_DIR).mkdir(parents=True)
    frame = {
        k: np.zeros(f["shape"], dtype=np.uint8 if f["dtype"] == "image" else f["dtype"])
        for k, f in feats.items()
    }
    first = writer.write_round_shard(out, 4, [frame], feats, {"index": 4, "attempt": 1})
    again = writer.write_round_shard(out, 4, [frame], feats, {"index": 4, "attempt": 2})
    assert first == again
    assert writer.finished_rounds(out) == {4: {"index": 4, "attempt": 1}}
    assert [p.name for p in (out / writer.ROUNDS_DIR).iterdir()] == ["round_000004"]


def test_a_resume_waits_for_a_live_writer_of_this_host(tmp_path):
    """A round still being written by a live process (a killed driver's worker that has not
    noticed yet) is not deleted under it: the resume waits, or says who still writes."""
    from grasp_mars.io import UserError

    out = tmp_path / "run"
    (out / writer.ROUNDS_DIR).mkdir(parents=True)
    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(1.0)"])
    tmp = writer.shard_dir(out, 3).with_name(f"round_000003.tmp-{writer.HOST}-{proc.pid}-ab12")
    tmp.mkdir()
    stale = writer.shard_dir(out, 4).with_name(f"round_000004.tmp-{writer.HOST}-99999999-cd34")
    stale.mkdir()  # its writer is gone
    with pytest.raises(UserError, match=f"still being written by process {proc.pid}"):
        writer.remove_unfinished(out, wait_s=0.2)
    assert tmp.exists() and stale.exists()
    t0 = time.perf_counter()
    removed = writer.remove_unfinished(out, wait_s=30)
    proc.wait()
    assert sorted(removed) == sorted([tmp.name, stale.name])
    assert time.perf_counter() - t0 < 20 and not tmp.exists() and not stale.exists()
