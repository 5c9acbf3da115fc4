"""Where a loop stopped running: its gaps over a threshold, with when they happened.

A real-time loop (the HIL simulator's physics, an emulator's serving loop) that is held
up shows it as a gap between two of its iterations. :class:`GapMeter` keeps the longest
gap, a count of those over a threshold and the latest of them with their times, so a
node can say afterwards which thread stopped, when and for how long; threads stopped
together at the same moment point at the process (the GIL, CPU starvation), one thread
alone at what it was doing. No rclpy; the clock is the caller's.
"""

from __future__ import annotations

import collections
import dataclasses
import threading


@dataclasses.dataclass(frozen=True)
class Gap:
    """One gap: it ended at ``end`` (the caller's clock, s) and lasted ``length`` s;
    ``detail`` is what the caller measured of it (e.g. how a slow step split)."""

    end: float
    length: float
    detail: tuple[float, ...] = ()

    @property
    def start(self) -> float:
        return self.end - self.length


class GapMeter:
    """Gaps between the calls of :meth:`tick`; thread-safe for one ticking thread and
    any number of readers."""

    def __init__(self, threshold_s: float, keep: int = 32) -> None:
        if threshold_s <= 0.0:
            raise ValueError(f'threshold_s must be > 0, got {threshold_s}')
        self.threshold_s = threshold_s
        self.count = 0  #: gaps over the threshold since the start
        self.max_s = 0.0  #: the longest gap since the start
        self._last: float | None = None
        self._recent: collections.deque[Gap] = collections.deque(maxlen=keep)
        self._unread: collections.deque[Gap] = collections.deque(maxlen=keep)
        self._lock = threading.Lock()

    def tick(self, now: float) -> float:
        """One iteration at ``now``; returns the gap since the previous one (0 at first)."""
        last, self._last = self._last, now
        if last is None:
            return 0.0
        gap = now - last
        self.observe(now, gap)
        return gap

    def observe(self, end: float, length: float, detail: tuple[float, ...] = ()) -> None:
        """Note a span measured elsewhere (a step that took ``length`` s, ending at ``end``),
        with ``detail`` kept beside it when it is over the threshold."""
        if length > self.max_s:
            self.max_s = length
        if length > self.threshold_s:
            event = Gap(end, length, detail)
            with self._lock:
                self.count += 1
                self._recent.append(event)
                self._unread.append(event)

    def restart(self) -> None:
        """Forget the previous tick (a loop that paused on purpose, e.g. unplugged)."""
        self._last = None

    def recent(self) -> list[Gap]:
        """The latest gaps over the threshold, oldest first."""
        with self._lock:
            return list(self._recent)

    def unread(self) -> list[Gap]:
        """The gaps over the threshold since the previous call (for a periodic log)."""
        with self._lock:
            events = list(self._unread)
            self._unread.clear()
        return events
