"""Helpers the benchmarks share (not a benchmark: run_all loads only ``bench_*.py``)."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time

import numpy as np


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


def per_cpu_steal() -> list[float]:
    """Steal jiffies of each CPU since boot (``/proc/stat``'s ``cpuN`` lines)."""
    with open('/proc/stat') as f:
        rows = [line.split() for line in f if line.startswith('cpu') and line[3].isdigit()]
    return [float(r[8]) if len(r) > 8 else 0.0 for r in rows]


class StealSampler(threading.Thread):
    """Per-CPU VM steal, sampled every ``period_s`` on CLOCK_MONOTONIC, so a stall logged
    with its monotonic time can be checked against what the hypervisor took meanwhile.
    ``/proc/stat`` counts in jiffies (USER_HZ, 10 ms)."""

    def __init__(self, period_s: float = 0.01) -> None:
        super().__init__(name='steal-sampler', daemon=True)
        self.period_s = period_s
        self.samples: list[tuple[float, list[float]]] = []
        self._halt = threading.Event()

    def run(self) -> None:
        while not self._halt.is_set():
            self.samples.append((time.monotonic(), per_cpu_steal()))
            self._halt.wait(self.period_s)

    def stop(self) -> None:
        self._halt.set()
        self.join(timeout=5.0)

    def _arrays(self) -> tuple[np.ndarray, np.ndarray]:
        times = np.array([t for t, _ in self.samples])
        steal = np.array([s for _, s in self.samples]) * 1000.0 / os.sysconf('SC_CLK_TCK')
        return times, steal

    def steal_ms(self, start: float, end: float, margin_s: float = 0.02) -> list[float]:
        """Steal (ms) per CPU between the samples around ``[start, end]``."""
        times, steal = self._arrays()
        a, b = np.searchsorted(times, [start - margin_s, end + margin_s])
        b = min(b, len(times)) - 1
        if b <= a:
            return []
        return [round(float(v), 1) for v in steal[b] - steal[a]]

    def bursts(self, window_s: float = 0.2, min_ms: float = 30.0) -> list[dict]:
        """Windows of ``window_s`` in which one CPU lost at least ``min_ms`` to steal."""
        times, steal = self._arrays()
        if len(times) < 2:
            return []
        first = np.searchsorted(times, times - window_s)
        lost = steal - steal[first]
        spans: list[list[int]] = []  # [first sample, last sample] of each burst
        for i in np.flatnonzero(lost.max(axis=1) >= min_ms):
            if spans and first[i] <= spans[-1][1]:  # the same burst, still open
                spans[-1][1] = int(i)
            else:
                spans.append([int(first[i]), int(i)])
        return [{'start': round(float(times[a]), 3), 'end': round(float(times[b]), 3),
                 'steal_ms': [round(float(v), 1) for v in steal[b] - steal[a]]}
                for a, b in spans]
