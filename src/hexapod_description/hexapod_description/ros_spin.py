"""Spin a node until SIGINT or SIGTERM, stopping between callbacks.

rclpy's default signal handler shuts the context down at once, even in the middle of a
timer callback, whose next ``publish`` then raises ("publisher's context is invalid") and
the node exits 1 on a plain Ctrl-C. A node that calls :func:`init_without_signal_handlers`
instead of ``rclpy.init`` and spins with :func:`spin_until_signal` stops on a flag that is
read between callbacks, then tears down normally. rclpy is imported here, not at package
import, so the constants stay importable without ROS.
"""

from __future__ import annotations

import signal
from typing import Any, Sequence

#: How long one wait for work lasts before the stop flag is read again (s).
SPIN_TIMEOUT_S = 0.1


def init_without_signal_handlers(args: Sequence[str] | None = None) -> list[int]:
    """``rclpy.init`` without rclpy's signal handlers; returns the list a signal fills."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=None if args is None else list(args),
               signal_handler_options=SignalHandlerOptions.NO)
    received: list[int] = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda number, _frame: received.append(number))
    return received


def spin_until_signal(node: Any, received: list[int]) -> None:
    """Spin ``node`` on a single-threaded executor until ``received`` holds a signal or
    the context is shut down from elsewhere; either way it returns, for the caller's
    teardown. (No KeyboardInterrupt can come: the handlers above only fill the list.)"""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not received and rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
    except ExternalShutdownException:
        pass
