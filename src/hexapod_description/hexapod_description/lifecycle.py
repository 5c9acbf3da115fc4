"""Lifecycle nodes that answer a request for an unavailable transition instead of dying.

rclpy's ``~/change_state`` service (Jazzy) triggers the requested transition id without
checking it against the current state; the state machine raises ``RCLError`` inside the
service callback and the executor re-raises it, so ``activate`` sent to an unconfigured
driver (a configure that just failed, an operator's script) kills the node.
:func:`refuse_unavailable_transitions` puts a check in front of that callback: an id that
is not available now is refused (``success: false``) with a warning, and the node keeps
running. Requests by label are left to rclpy, which already refuses unknown labels.
"""

from __future__ import annotations

from typing import Any


def refuse_unavailable_transitions(node: Any) -> None:
    """Guard ``node``'s (an ``rclpy.lifecycle.LifecycleNode``) change_state service."""
    service = node._service_change_state  # rclpy's own service of the lifecycle mixin
    original = service.callback

    def checked(request: Any, response: Any) -> Any:
        transition = request.transition
        if not transition.label:
            available = {t[0] for t in node._state_machine.available_transitions}
            if transition.id not in available:
                state = node._state_machine.current_state[1]
                node.get_logger().warning(
                    f'change_state: transition {transition.id} is not available from '
                    f'"{state}" (available: {sorted(available)}); refused')
                response.success = False
                return response
        return original(request, response)

    service.callback = checked
