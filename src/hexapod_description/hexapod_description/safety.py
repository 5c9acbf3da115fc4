"""The safety states every commanding node goes through (docs/design.md §7).

One enum for the driver, the policy's supervisor and the RTMG commander, so a status,
a log line and a test mean the same thing by ``safe`` whichever node says it:

* ``standby``: nothing commanded yet (the node waits for its inputs or ``~/enable``);
* ``active``: commands flow;
* ``safe``: a fault or an explicit stop; what the node then sends (damping, nothing,
  torque off) is its own, documented in its README. Leaving it takes ``~/enable``
  (the driver: a fresh command after its fault cleared).
"""

from __future__ import annotations

import enum


class SafetyState(str, enum.Enum):
    """A node's safety state; the value is what diagnostics and logs show."""

    STANDBY = 'standby'
    ACTIVE = 'active'
    SAFE = 'safe'

    def __str__(self) -> str:
        return self.value

    def __format__(self, spec: str) -> str:
        return format(self.value, spec)
