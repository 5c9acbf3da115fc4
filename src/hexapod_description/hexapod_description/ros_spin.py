"""Spin a node until SIGINT or SIGTERM, stopping between callbacks.

rclpy's default signal handler shuts the context down at once, even in the middle of a
timer callback, whose next ``publish`` then raises ("publisher's context is invalid") and
the node exits 1 on a plain Ctrl-C. A node that calls :func:`init_without_signal_handlers`
instead of ``rclpy.init`` and spins with :func:`spin_until_signal` stops on a flag that is
read between callbacks, then tears down normally. rclpy is imported here, not at package
import, so the constants stay importable without ROS.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
import traceback
from typing import Any, Callable, Sequence

from hexapod_description import realtime

#: rmw_fastrtps' publication mode; every node executable defaults it to ASYNCHRONOUS.
PUBLICATION_MODE_ENV = 'RMW_FASTRTPS_PUBLICATION_MODE'
#: How long one wait for work lasts before the stop flag is read again (s).
SPIN_TIMEOUT_S = 0.1
#: The same while a stopping node drains its subscriptions (s).
DRAIN_SPIN_TIMEOUT_S = 0.02


#: What :func:`init_without_signal_handlers` applied of ``HEXAPOD_REALTIME`` (logged by
#: :func:`spin_until_signal` through the node's logger).
_realtime_notes: list[str] = []
#: Stop signals received between :func:`record_stop_signals` and
#: :func:`init_without_signal_handlers` (while a node imports MuJoCo or onnxruntime).
_early_signals: list[int] = []


def record_stop_signals() -> None:
    """From now on SIGINT and SIGTERM are recorded, not raised.

    Called first thing by an executable (:func:`deferred_main`): a stop that comes while
    it still imports (seconds on a busy machine) then ends in the node's normal teardown
    and exit 0, not in a KeyboardInterrupt traceback or death by the signal (exit -2).
    """
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda number, _frame: _early_signals.append(number))


def deferred_main(target: str) -> Callable[[], int]:
    """A console-script entry point for ``'package.module:function'``.

    It records stop signals, then imports the module and runs the function, so the
    package's ``__init__`` (light) is all that runs before signals are handled.
    """
    module_name, _, function_name = target.partition(':')

    def entry() -> int:
        record_stop_signals()
        return getattr(importlib.import_module(module_name), function_name)()

    entry.__doc__ = f'Run {target}, stop signals recorded before its module is imported.'
    return entry


def init_without_signal_handlers(args: Sequence[str] | None = None) -> list[int]:
    """``rclpy.init`` without rclpy's signal handlers; returns the list a signal fills
    (already holding any stop signal that came since :func:`record_stop_signals`)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    try:
        settings = realtime.from_environment()  # a typo in the robot's settings stops here
    except realtime.RealtimeError as exc:
        raise SystemExit(f'{realtime.ENV_VAR}: {exc}') from exc
    # Before rclpy.init: the DDS threads it starts inherit the affinity, and their
    # buffers are locked. The priority comes once the node is built (spin_until_signal),
    # for every thread then, so the start-up's work does not starve the kernel's workers.
    _realtime_notes[:] = realtime.prepare(settings)
    # Fast DDS delivers from its own thread: a peer killed while it held its shared-memory
    # port's mutex froze a synchronous publish() for 1.5 s (bench_peer_kill: 1 of 50
    # kills; asynchronous, longest gap 30 ms). The environment may still choose.
    os.environ.setdefault(PUBLICATION_MODE_ENV, 'ASYNCHRONOUS')
    rclpy.init(args=None if args is None else list(args),
               signal_handler_options=SignalHandlerOptions.NO)
    received: list[int] = list(_early_signals)
    _early_signals.clear()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda number, _frame: received.append(number))
    return received


def refreeze_gc(node: Any, moment: str) -> None:
    """``realtime.refreeze`` with this process's settings, said on ``node``'s logger; a
    node calls it where its loop starts (the settings were checked at init)."""
    try:
        settings = realtime.from_environment()
    except realtime.RealtimeError:
        return
    for note in realtime.refreeze(settings, moment):
        node.get_logger().info(f'real-time: {note}')


def spin_until_signal(node: Any, received: list[int],
                      drain: Callable[[Any], bool] | None = None) -> None:
    """Spin ``node`` on a single-threaded executor until ``received`` holds a signal or
    the context is shut down from elsewhere; either way it returns, for the caller's
    teardown. (No KeyboardInterrupt can come: the handlers above only fill the list.)

    ``drain``: after a signal, spinning goes on while ``drain(node)`` is true, so a node
    that must not lose what is already in its subscriptions (the recorder) takes it.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    # The node is built: freeze what start-up made, raise every thread to its real-time
    # priority, and say what scheduling it got.
    # One call site per severity: rclpy refuses a call site whose severity changes
    # ("Logger severity cannot be changed between calls"), which a graph with some
    # settings granted and some refused would hit.
    settings = realtime.from_environment()
    notes = _realtime_notes + realtime.settle_gc(settings) + realtime.raise_priority(settings)
    for note in notes:
        if 'refused' in note:
            node.get_logger().warning(f'real-time: {note}')
        else:
            node.get_logger().info(f'real-time: {note}')
    _realtime_notes.clear()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not received and rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
        while drain is not None and rclpy.ok() and drain(node):
            executor.spin_once(timeout_sec=DRAIN_SPIN_TIMEOUT_S)
    except ExternalShutdownException:
        pass


#: Exit status of every node executable (``--help`` documents them).
EXIT_OK = 0  #: stopped by SIGINT / SIGTERM or an external shutdown; also --help
EXIT_FAILED = 1  #: an unexpected error while running
EXIT_REFUSED = 2  #: refused to start: arguments, parameters, model file or device set-up


class StartupError(Exception):
    """A node cannot start with what it was given; the message says what to fix."""


def run_node(table: Any, build: Callable[[], Any], args: Sequence[str] | None = None,
             start: Callable[[Any], None] | None = None,
             refuse: tuple[type[Exception], ...] = (),
             drain: Callable[[Any], bool] | None = None) -> int:
    """The ``main()`` of every node: ``--help``, init, build, spin, teardown, exit status.

    Args:
        table: the node's :class:`~hexapod_description.params.ParamTable` (``--help``,
            the logger name of a refusal).
        build: constructs the node; a ``ParameterError`` or :class:`StartupError` from
            it is a refusal (logged FATAL, :data:`EXIT_REFUSED`).
        args: a full argv (program name first), default ``sys.argv``.
        start: called with the node before spinning (e.g. lifecycle autostart).
        refuse: further exception types that are a refusal to start (a bad model file).
        drain: see :func:`spin_until_signal`.
    """
    import rclpy
    from rclpy.utilities import remove_ros_args

    from hexapod_description.params import ParameterError

    argv = list(sys.argv if args is None else args)
    logger = rclpy.logging.get_logger(table.node)
    try:
        user_args = remove_ros_args(argv)[1:]
    except Exception as exc:  # rclpy's RCLInvalidROSArgsError
        logger.fatal(f'invalid --ros-args: {exc}. YAML reads a bare y, n, yes, no, on or off '
                     'as a boolean: quote such strings')
        return EXIT_REFUSED
    if {'-h', '--help'} & set(user_args):
        print(table.help_text())
        return EXIT_OK
    if user_args:
        logger.fatal(f'unexpected arguments {user_args} (parameters go after --ros-args: '
                     f'-p NAME:=VALUE; --help lists them)')
        return EXIT_REFUSED
    refusals: tuple[type[Exception], ...] = (ParameterError, StartupError, *refuse)
    received = init_without_signal_handlers(argv)  # Ctrl-C stops between callbacks
    node = None
    status = EXIT_OK
    try:
        node = build()
        if start is not None:
            start(node)
        spin_until_signal(node, received, drain)
    except refusals as exc:
        logger.fatal(f'refusing to start: {exc}')
        status = EXIT_REFUSED
    except Exception:  # logged with its traceback, then a clear exit status
        logger.fatal('failed:\n' + traceback.format_exc())
        status = EXIT_FAILED
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status
