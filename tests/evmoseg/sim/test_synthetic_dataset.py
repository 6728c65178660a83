"""`python -m evmoseg.sim.dataset --jobs N`: workers die with the command, even one killed with
SIGKILL; they never rename a sequence into --out after it; a rerun removes what a killed run left.
"""

from __future__ import annotations

import functools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from evmoseg.cli import ParentGoneError, require_parent
from evmoseg.staging import remove_stale_staging, staged_directory

LINUX = sys.platform.startswith("linux")


def dead_pid() -> int:
    """The id of a process that has exited (and been reaped)."""
    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid


def children(pid: int) -> list[int]:
    """Ids of the live child processes of `pid` (Linux /proc)."""
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            kids.append(int(stat.parent.name))
    return kids


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def start_two_workers(tmp_path: Path, duration_s: float) -> tuple[subprocess.Popen, Path]:
    """Start `python -m evmoseg.sim.dataset --jobs 2` on two sequences of `duration_s` (long
    enough to be stopped mid-sequence) and wait until both workers write their staging
    folders; (the process, its --out)."""
    config = {
        "resolution": [64, 48],
        "duration_s": duration_s,
        "splits": {
            "train": [{"seq": "a", "profile": "city", "seed": 1}],
            "val": [{"seq": "b", "profile": "dynamic", "seed": 2}],
        },
    }
    (tmp_path / "dataset.yaml").write_text(yaml.safe_dump(config))
    out = tmp_path / "data"
    cmd = [sys.executable, "-m", "evmoseg.sim.dataset", "--out", str(out), "--jobs", "2"]
    proc = subprocess.Popen([*cmd, "--config", str(tmp_path / "dataset.yaml"), "--no-progress"])
    deadline = time.monotonic() + 120
    while len(staging(out)) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    if len(staging(out)) < 2:
        proc.kill()
        pytest.fail("both workers should be writing")
    return proc, out


def staging(out: Path) -> list[Path]:
    return sorted(out.glob("*/.*.tmp"))


@pytest.mark.slow
def test_sigterm_stops_the_parallel_workers_and_removes_their_staging(tmp_path):
    proc, out = start_two_workers(tmp_path, 20.0)
    try:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=60) == 130
    finally:
        proc.kill()
    time.sleep(2)  # a surviving worker would still be writing its staging folder
    assert staging(out) == [] and not (out / "train" / "a").exists()


@pytest.mark.skipif(not LINUX, reason="workers follow their parent through Linux prctl")
def test_sigkill_of_the_command_ends_its_workers_and_nothing_is_renamed_in(tmp_path):
    proc, out = start_two_workers(tmp_path, 30.0)
    workers: list[int] = []
    try:
        workers = children(proc.pid)
        assert len(workers) >= 2
        proc.send_signal(signal.SIGKILL)  # no handler runs: the workers are on their own
        proc.wait(timeout=10)
        deadline = time.monotonic() + 60
        while any(alive(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not any(alive(w) for w in workers), "a worker outlived the killed command"
    finally:
        proc.kill()
        for pid in [w for w in workers if alive(w)]:  # stop what a failure left running
            os.kill(pid, signal.SIGKILL)
    assert not (out / "train" / "a").exists() and not (out / "val" / "b").exists()
    deadline = time.monotonic() + 30  # a worker may still be removing its staging folder
    while staging(out) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert staging(out) == []  # each worker removed its own staging folder on the way out


def test_a_worker_whose_parent_died_renames_nothing(tmp_path):
    final = tmp_path / "train" / "seq"
    gone = functools.partial(require_parent, dead_pid())
    with pytest.raises(ParentGoneError, match="gone"), staged_directory(final, True, gone) as tmp:
        (tmp / "events").mkdir()
    assert not final.exists() and list(final.parent.iterdir()) == []
    ours = functools.partial(require_parent, os.getppid())
    with staged_directory(final, True, ours) as tmp:
        (tmp / "events").mkdir()
    assert (final / "events").is_dir()


def test_a_rerun_removes_only_the_staging_folders_of_killed_runs(tmp_path):
    split = tmp_path / "train"
    killed = split / f".seq.{dead_pid()}.k1ll3d.tmp"
    running = split / f".seq.{os.getpid()}.l1v3.tmp"  # a run still at work
    other = split / f".seq_b.{dead_pid()}.0ther.tmp"  # another sequence's
    foreign = split / ".seq.notours.tmp"  # not a staging folder of ours
    for folder in (killed, running, other, foreign):
        (folder / "events").mkdir(parents=True)
    assert remove_stale_staging(split / "seq") == [killed]
    assert not killed.exists() and running.is_dir() and other.is_dir() and foreign.is_dir()


def test_the_dataset_command_clears_a_killed_runs_staging_folders(tmp_path):
    from evmoseg.sim.synthetic_dataset import DatasetConfig, generate_dataset

    config = DatasetConfig(
        resolution=(64, 48),
        duration_s=0.2,
        splits={"train": [{"seq": "a", "profile": "city", "seed": 1}]},
    )
    generate_dataset(tmp_path, config, progress=False)
    stale = tmp_path / "train" / f".a.{dead_pid()}.k1ll3d.tmp"
    (stale / "events").mkdir(parents=True)
    assert generate_dataset(tmp_path, config, progress=False) == []  # complete: skipped
    assert not stale.exists() and (tmp_path / "train" / "a").is_dir()


def test_parallel_workers_end_quietly_when_done(tmp_path):
    config = {
        "resolution": [64, 48],
        "duration_s": 0.2,
        "splits": {"train": [{"seq": "a", "seed": 1}, {"seq": "b", "seed": 2}]},
    }
    (tmp_path / "dataset.yaml").write_text(yaml.safe_dump(config))
    cmd = [sys.executable, "-m", "evmoseg.sim.dataset", "--out", str(tmp_path / "data")]
    cmd += ["--jobs", "2", "--config", str(tmp_path / "dataset.yaml"), "--no-progress"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr and "KeyboardInterrupt" not in proc.stderr
    assert (tmp_path / "data" / "train" / "a").is_dir() and (
        tmp_path / "data" / "train" / "b"
    ).is_dir()


def test_a_sequence_may_have_its_own_resolution(tmp_path):
    from evmoseg.data import open_sequence
    from evmoseg.sim.synthetic_dataset import DatasetConfig, generate_dataset

    config = DatasetConfig.model_validate(
        {
            "resolution": [64, 48],
            "duration_s": 0.25,
            "splits": {
                "test": [
                    {"seq": "coarse", "profile": "city", "seed": 5},
                    {"seq": "fine", "profile": "city", "seed": 5, "resolution": [96, 72]},
                ]
            },
        }
    )
    generate_dataset(tmp_path, config, progress=False)
    assert open_sequence(tmp_path, "coarse").resolution == (64, 48)
    assert open_sequence(tmp_path, "fine").resolution == (96, 72)
    same = {"seq": "again", "profile": "city", "seed": 5, "resolution": [64, 48]}
    with pytest.raises(ValueError, match="identical"):
        DatasetConfig.model_validate(
            {"resolution": [64, 48], "splits": {"test": [same, {**same, "seq": "twice"}]}}
        )
