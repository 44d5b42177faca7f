"""Signals and pipes, in real processes: Ctrl-C is one line and exit 130 with nothing left behind,
a closed pipe ends quietly (exit 141), and two live runs never share an output directory."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

ENV = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}


def _start(*argv, **kwargs):
    return subprocess.Popen(
        [sys.executable, "-m", "drake_crane.cli", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
        **kwargs,
    )


def _alive(pid):
    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def _wait_for(path, proc, timeout=60):
    deadline = time.monotonic() + timeout
    while not path.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, f"{path} never appeared"
        time.sleep(0.02)


@pytest.mark.parametrize(
    "argv, group",
    [
        (["simulate", "--tf", "10"], False),
        # A terminal's Ctrl-C reaches the whole process group, the pool's workers too.
        (["reproduce", "--jobs", "2"], True),
    ],
    ids=["simulate", "reproduce"],
)
def test_ctrl_c_is_one_line_exit_130_and_leaves_nothing(argv, group, tmp_path):
    out = tmp_path / "new" / "out"
    proc = _start(*argv, "--out", str(out), start_new_session=True)
    _wait_for(out / ".drake-crane.lock", proc)  # held from before the first simulation
    time.sleep(1.5)
    workers = [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]
    if group:
        assert workers
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 130
    assert (stdout, stderr) == ("", "drake-crane: interrupted\n")
    assert list(tmp_path.iterdir()) == []  # no lock, no partial results, no directory
    deadline = time.monotonic() + 5
    while any(_alive(p) for p in workers):
        assert time.monotonic() < deadline, [psutil.Process(p).cmdline() for p in workers]
        time.sleep(0.1)


@pytest.mark.parametrize(
    "argv",
    [["simulate", "--tf", "2.5", "--stop-time", "0.05"], ["diagram", "--out", "crane.dot"]],
    ids=["simulate", "diagram"],
)
def test_a_closed_pipe_ends_quietly(argv, tmp_path):
    proc = _start(*argv, cwd=tmp_path)
    proc.stdout.close()  # the reader is gone before anything is written
    stderr = proc.stderr.read()
    assert proc.wait(timeout=60) == 141
    assert stderr == ""


def test_a_second_reproduce_on_the_same_out_exits_2_and_mixes_nothing(tmp_path):
    out = tmp_path / "results"
    argv = ["reproduce", "--jobs", "1", "--stop-time", "0.2", "--out", str(out)]
    first = _start(*argv)
    _wait_for(out / ".drake-crane.lock", first)
    second = _start(*argv, "--payload", "100")
    stdout, stderr = second.communicate(timeout=60)
    assert second.returncode == 2 and stdout == ""
    assert stderr == (
        f"drake-crane: error: --out {out}: another drake-crane run (pid {first.pid}) is "
        "writing it; wait for it or choose another\n"
    )
    stdout, stderr = first.communicate(timeout=120)
    assert first.returncode == 0, stderr
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(
        ["energy.png", "reproduce.json"]
        + [f"{kind}_tf{t}.png" for kind in ("tracking", "pressures") for t in ("2.5", "5", "10")]
    )
    assert '"payload_kg": 0.0' in (out / "reproduce.json").read_text()
