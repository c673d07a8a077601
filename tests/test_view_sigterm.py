"""Issue 26 item 5: SIGTERM to a command serving the view frees the view's semaphores and shared memory (killed by
the default action, the process left them to multiprocessing's resource tracker, which warns "leaked")."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("viser", reason="viser (a dependency of the view) is not installed")
SRC = Path(__file__).resolve().parents[1] / "src"


def _shm() -> set[str]:
    return set(os.listdir("/dev/shm")) if os.path.isdir("/dev/shm") else set()


def _mapped_shm(pid: int) -> set[str]:
    """The shared-memory blocks process ``pid`` has mapped (its own: other processes' blocks do not count)."""
    with open(f"/proc/{pid}/maps") as f:
        return {line.split("/dev/shm/")[1].strip() for line in f if "/dev/shm/psm_" in line}


@pytest.mark.parametrize("to_group", [False, True], ids=["process", "process group"])
def test_sigterm_frees_the_views_shared_memory(tmp_path, to_group):
    env = {**os.environ, "PYTHONPATH": f"{SRC}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    p = subprocess.Popen([sys.executable, "-m", "origami_haptics.cli.main", "demo", "surface", "--interactive",
                          "--port", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                         start_new_session=True)
    try:
        line = p.stdout.readline()  # blocks until the view is up and its address printed (or the command ended)
        assert "open http" in line, line + p.stderr.read()
        during = _mapped_shm(p.pid)
        assert len(during) >= 2, "the view's two channels should be in shared memory while it runs"
        if to_group:
            os.killpg(p.pid, signal.SIGTERM)
        else:
            p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert "leaked" not in err, err
    assert not (during & _shm()), f"left in /dev/shm: {sorted(during & _shm())}"
