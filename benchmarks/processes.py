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


def cpu_times() -> tuple[float, float]:
    """(steal, total) jiffies of all CPUs since boot, from /proc/stat."""
    with open('/proc/stat') as f:
        fields = [float(v) for v in f.readline().split()[1:]]
    return fields[7] if len(fields) > 7 else 0.0, sum(fields)


def steal_share(since: tuple[float, float]) -> float:
    """Share of CPU time the hypervisor took (VM steal) since ``cpu_times()`` was ``since``."""
    steal, total = cpu_times()
    return round((steal - since[0]) / (total - since[1]), 4) if total > since[1] else 0.0
