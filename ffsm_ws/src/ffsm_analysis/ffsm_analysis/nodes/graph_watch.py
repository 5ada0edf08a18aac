"""No silent impostor: a running node watches the graph for its own name and servers (#31, R5).

:func:`~ffsm_analysis.nodes.require_unique_name` refuses to *start* beside a node of the same
name; a node started *after* ours (a plain rclpy node named ``/ffsm/analysis``) used to share
its services silently and answer calls with made-up values.  :class:`GraphWatch` checks every
``period`` seconds (a timer in its own callback group, so a busy node still checks; a few graph
queries, well under a millisecond) that

* exactly one node on the graph has this node's fully qualified name, and
* each of its services (and each action's ``send_goal`` service) has exactly one server;

anything else is logged as an error (once per change) and published on ``/diagnostics``
(``diagnostic_msgs/DiagnosticArray``, level ERROR, the duplicate named in the message and the
values); a clean graph is published as level OK.  ROS 2 cannot tell the two servers apart: the
remedy is SROS2 (``config/sros2``, ``docs/trust.md``), where an impostor has no enclave that
allows it to serve these names.
"""

from __future__ import annotations

import threading
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup

DIAGNOSTICS_TOPIC = '/diagnostics'
WATCH_PERIOD_S = 2.0


class GraphWatch:
    """Periodic duplicate-name and duplicate-server check of ``node`` (see the module)."""

    def __init__(self, node: Any, services: list[str], actions: list[str] = (),
                 period: float = WATCH_PERIOD_S) -> None:
        self.node = node
        ns = node.get_namespace().rstrip('/')
        self.services = [s if s.startswith('/') else f'{ns}/{s}' for s in services]
        self.services += [(a if a.startswith('/') else f'{ns}/{a}') + '/_action/send_goal'
                          for a in actions]
        self.problems: list[str] = []
        self.checks = 0
        self.pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._lock = threading.Lock()
        self._stopped = False
        self.timer = node.create_timer(period, self._tick,
                                       callback_group=MutuallyExclusiveCallbackGroup())

    def _tick(self) -> None:
        with self._lock:                  # never a graph query while the node shuts down
            if not self._stopped:
                self.check()

    def stop(self) -> None:
        """No more checks (shutdown): cancel the timer and wait for a running check."""
        self._stopped = True
        self.timer.cancel()
        with self._lock:
            pass

    def _duplicates(self) -> list[tuple[str, str]]:
        """(key, what) of every duplicate on the graph now."""
        node = self.node
        me = (node.get_name(), node.get_namespace())
        out = []
        same = sum(1 for n in node.get_node_names_and_namespaces() if n == me)
        if same > 1:
            out.append(('duplicate_node', f'{same} nodes named {node.get_fully_qualified_name()}'))
        for srv in self.services:
            count = node.count_services(srv)
            if count > 1:
                name = srv.replace('/_action/send_goal', ' (action)')
                out.append(('duplicate_server', f'{count} servers of {name}'))
        return out

    def check(self) -> list[str]:
        """Check the graph now, log a change, publish the status; the problems found."""
        node = self.node
        found = self._duplicates()
        problems = [what for _, what in found]
        fqn = node.get_fully_qualified_name()
        if problems != self.problems:
            if problems:
                node.get_logger().error(
                    f'impostor on the graph: {"; ".join(problems)}: calls to these names may be '
                    'answered by another process (ROS 2 cannot tell which); stop it, or deploy '
                    'with SROS2 (docs/trust.md)')
            else:
                node.get_logger().info('graph: no duplicate of this node or its servers now')
        self.problems = problems
        self.checks += 1
        status = DiagnosticStatus(
            level=DiagnosticStatus.ERROR if problems else DiagnosticStatus.OK,
            name=f'{fqn}: graph identity', hardware_id=fqn,
            message=('; '.join(problems) if problems
                     else 'one node of this name, one server of each service'),
            values=[KeyValue(key=key, value=what) for key, what in found])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = node.get_clock().now().to_msg()
        self.pub.publish(msg)
        return problems
