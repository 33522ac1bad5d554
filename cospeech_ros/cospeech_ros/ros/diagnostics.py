"""Reading the nodes' statuses from /diagnostics (every node publishes there, by convention)."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

PERIOD_S = 1.0      # every node's status on /diagnostics, once a second


def status_name(node) -> str:
    """A node's status name: its full name without the leading slash (robot1/gesture_node).

    Two robots on one /diagnostics can be told apart; at the root it is just the node's name.
    """
    return node.get_fully_qualified_name().lstrip('/')


def diagnostic_array(name: str, hardware_id: str, once, errors: frozenset, values: dict,
                     stamp) -> DiagnosticArray:
    """A node's status on /diagnostics, its level from the causes active in `once`.

    ERROR when one of `errors` is active in `once` (an OncePerCause), WARN when another cause
    is, else OK; the message names the active causes.
    """
    active = sorted(once.active)
    level = DiagnosticStatus.ERROR if errors & set(active) else \
        DiagnosticStatus.WARN if active else DiagnosticStatus.OK
    status = DiagnosticStatus(name=name, hardware_id=hardware_id, level=level,
                              message=('problems: ' + ', '.join(active)) if active else 'ok')
    status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    array = DiagnosticArray(status=[status])
    array.header.stamp = stamp
    return array


def status_values(array, name: str) -> dict[str, str] | None:
    """The key/values of the status called `name` in a DiagnosticArray, or None if absent."""
    for status in array.status:
        if status.name == name:
            return {kv.key: kv.value for kv in status.values}
    return None
