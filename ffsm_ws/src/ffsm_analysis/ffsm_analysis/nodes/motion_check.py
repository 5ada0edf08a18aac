"""What the planner accepts from ``mlcc_result`` before republishing it (issue #31, R1).

A result is republished only when

* its **publisher** (the GID its reception recorded, :mod:`ffsm_analysis.nodes.origin`) is the
  configured analysis node's only publisher on the topic: a peer that published and left the
  graph before the callback ran is not taken for the analysis node any more;
* it is **fresh**: not byte for byte a result already republished, and not older (publication
  sequence) than one already taken from the same publisher;
* its **fields** are consistent (``q_ini`` is the motion's first sample, the payload mass is the
  inertia's, ``lambda_max <= lambda_upper``) and the motion is **physical** on the planner's
  own model at every sample (:func:`~ffsm_analysis.motion.plan_check.verify_motion`);
* it is **feasible**, unless the operator allows otherwise (parameter ``publish_infeasible``).

Every refusal is a :class:`~ffsm_analysis.nodes.conversions.RequestError` naming the field.
"""

from __future__ import annotations

from collections import deque
import time
from typing import Any

import numpy as np
import pinocchio as pin

from ffsm_analysis.motion.plan_check import MotionRejected, verify_motion
from ffsm_analysis.nodes import requests as rq
from ffsm_analysis.nodes.conversions import RequestError
from ffsm_analysis.nodes.origin import Origin

GRAPH_WAIT_S = 2.0           # a genuine publisher's GID can reach the graph after its sample
SEQUENCE_UNSUPPORTED = 2**64 - 1      # RMW_MESSAGE_INFO_SEQUENCE_NUMBER_UNSUPPORTED


class ResultGate:
    """Publisher identity and freshness of the results one planner receives."""

    def __init__(self, node: Any, analysis_node: str, remember: int = 64) -> None:
        self.node = node
        self.expected = (node.get_namespace(), analysis_node)
        self.seen: deque[str] = deque(maxlen=remember)
        self.last_sequence: dict[bytes, int] = {}

    def expected_name(self) -> str:
        """The analysis node's fully qualified name."""
        return '/'.join(self.expected).replace('//', '/')

    def identity(self, topic: str, origin: Origin | None) -> None:
        """Raise unless ``origin`` is the analysis node's only publisher on ``topic``."""
        if origin is None:
            raise RequestError(f'{topic}: the message carries no publisher identity (rcl take '
                               'with message info unavailable): not republished')
        deadline = time.monotonic() + GRAPH_WAIT_S
        while True:
            infos = self.node.get_publishers_info_by_topic(topic)
            sender = [i for i in infos if bytes(i.endpoint_gid) == origin.gid]
            mine = [i for i in infos if (i.node_namespace, i.node_name) == self.expected]
            if sender or time.monotonic() >= deadline:
                break
            time.sleep(0.1)                        # unknown GID: the graph may lag the sample
        who = ([f'{i.node_namespace.rstrip("/")}/{i.node_name}' for i in sender]
               or ['a publisher no longer on the graph'])
        if len(mine) > 1:
            raise RequestError(f'{topic}: {len(mine)} publishers named {self.expected_name()} '
                               '(an impostor, see /diagnostics): results ignored')
        if not any(bytes(i.endpoint_gid) == origin.gid for i in mine):
            raise RequestError(f'{topic}: sent by {who[0]} (GID {origin.gid_text}), not by '
                               f'{self.expected_name()} (parameter analysis_node)')

    def fresh(self, origin: Origin) -> None:
        """Raise for a replay (a result already republished) or a stale message."""
        if origin.digest in self.seen:
            raise RequestError('mlcc_result: a replay of a result already republished')
        last = self.last_sequence.get(origin.gid)
        if (origin.sequence != SEQUENCE_UNSUPPORTED and last is not None
                and origin.sequence <= last):
            raise RequestError(f'mlcc_result: stale (publication {origin.sequence} after '
                               f'{last} of the same publisher)')

    def accepted(self, origin: Origin) -> None:
        """Remember a republished result."""
        self.seen.append(origin.digest)
        if origin.sequence != SEQUENCE_UNSUPPORTED:
            self.last_sequence[origin.gid] = origin.sequence


def result_payload(msg: Any) -> pin.Inertia | None:
    """The result's payload inertia (None: no payload), every field checked."""
    for name in ('lambda_max', 'payload_mass', 'lambda_upper'):
        if not np.isfinite(getattr(msg, name)) or getattr(msg, name) < 0.0:
            raise RequestError(f'{name}: must be finite and >= 0')
    if msg.lambda_upper > 0.0 and msg.lambda_max > msg.lambda_upper * (1.0 + 1e-12):
        raise RequestError(f'lambda_max: {msg.lambda_max:.6g} above lambda_upper '
                           f'{msg.lambda_upper:.6g}')
    pi = msg.payload_inertia
    inertia = np.array([[pi.ixx, pi.ixy, pi.ixz], [pi.ixy, pi.iyy, pi.iyz],
                        [pi.ixz, pi.iyz, pi.izz]])
    com = np.array([pi.com.x, pi.com.y, pi.com.z])
    if not (np.all(np.isfinite(inertia)) and np.all(np.isfinite(com))
            and np.isfinite(pi.m) and pi.m >= 0.0):
        raise RequestError('payload_inertia: must be finite')
    if abs(pi.m - msg.payload_mass) > 1e-9 * max(1.0, abs(msg.payload_mass)):
        raise RequestError(f'payload_mass: {msg.payload_mass:.9g} kg is not the payload '
                           f'inertia\'s mass {pi.m:.9g} kg')
    return pin.Inertia(float(pi.m), com, inertia) if pi.m > 0.0 else None


def verify_result(msg: Any, system: Any, max_points: int,
                  allow_infeasible: bool = False) -> dict[str, float]:
    """Fields, feasibility and every sample of a received result's motion (see the module)."""
    payload = result_payload(msg)
    if not (msg.motion.feasible or allow_infeasible):
        raise RequestError('motion: not feasible (MotionPlan.feasible false): not republished '
                           '(node parameter publish_infeasible)')
    arrays = rq.motion_from_msg(msg.motion, system.joint_names, max_points)
    if len(msg.q_ini) and (len(msg.q_ini) != system.n or not np.allclose(
            np.asarray(msg.q_ini, dtype=float), arrays['q'][0], rtol=0.0, atol=1e-9)):
        raise RequestError('q_ini: not the first configuration of the motion')
    try:
        return verify_motion(system, arrays['times'], arrays['q'], arrays['qdot'],
                             arrays['base'], arrays['base_twist'], payload,
                             wheels=arrays['wheel_momentum'])
    except MotionRejected as exc:
        raise RequestError(str(exc)) from exc
