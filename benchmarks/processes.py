"""Helpers the benchmarks share (not a benchmark: run_all loads only ``bench_*.py``)."""

from __future__ import annotations

import signal
import subprocess


def stop(proc: subprocess.Popen, timeout_s: float = 10.0) -> None:
    """SIGINT (a ROS node's clean stop), then SIGKILL if it has not exited in time."""
    if proc.poll() is not None:
        return
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
