"""ROS 2 nodes of ffsm: thin layers that convert messages and call the core."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ffsm_analysis.model.errors import FfsmError

MAX_MESSAGE = 400          # characters of an error message that leave the node (issue #25, N6)
GRACE_S = 3.0
# From the first SIGINT/SIGTERM on, the process ends within this many seconds whatever its
# threads do (a graceful shutdown takes at most about GRACE_S after the spin returns).
HARD_DEADLINE_S = 2.0 * GRACE_S + 1.0
BACKSTOP_S = 5.0            # faulthandler's exit this long after the hard deadline


def error_message(exc: BaseException | str, limit: int = MAX_MESSAGE) -> str:
    """An error's message for a response or a log line, capped at ``limit`` characters.

    Messages echo request values (a name, a list); a 1 MB string must not come back as a 1 MB
    ``error_msg`` and 2 MB of log.  Longer messages keep their head and tail and say how long
    they were.
    """
    text = str(exc)
    if len(text) <= limit:
        return text
    keep = max(limit - 60, 20)
    return (f'{text[:keep * 3 // 4]} [... {len(text) - keep} of {len(text)} characters cut] '
            f'{text[-(keep // 4):]}')


Fail = Callable[[Any, Any, int, str], None]     # (node, response, error code, message)


def error_boundary(service: str, fail: Fail) -> Callable[[Callable], Callable]:
    """The one error boundary of a service callback ``(self, request, response)``.

    Any exception becomes an error code (``node._report``: INVALID_REQUEST for bad input,
    INTERNAL_ERROR logged with its traceback) and a capped message naming the field, which
    ``fail(node, response, code, message)`` writes into the response; the node keeps serving.
    """
    import functools

    def wrap(fn: Callable) -> Callable:
        @functools.wraps(fn)
        def handler(self: Any, request: Any, response: Any) -> Any:
            try:
                return fn(self, request, response)
            except Exception as exc:  # noqa: BLE001 - a request never takes the node down
                fail(self, response, self._report(exc, service), error_message(exc))
                return response
        return handler
    return wrap


def in_response(_node: Any, response: Any, code: int, message: str) -> None:
    """Errors of a response with its own ``error_code`` / ``error_msg``."""
    response.error_code, response.error_msg = code, message


def in_result(msg_type: Any) -> Fail:
    """Errors of a response whose ``result`` message carries them (MlccResult, ...)."""
    def fail(node: Any, response: Any, code: int, message: str) -> None:
        response.result = node._warn(msg_type(error_code=code, error_msg=message))
    return fail


class Deadline:
    """``cancel()`` callable of one request: True once ``seconds`` passed or ``stop`` is set.

    ``expired`` says afterwards whether it was the deadline (an error message names the node
    parameter ``parameter`` that set it).
    """

    def __init__(self, seconds: float, parameter: str, stop: Any = None,
                 also: Callable[[], bool] | None = None) -> None:
        import time

        self._clock = time.monotonic
        self.at = self._clock() + float(seconds)
        self.seconds, self.parameter, self.stop, self.also = seconds, parameter, stop, also
        self.expired = False

    def __call__(self) -> bool:
        if self._clock() > self.at:
            self.expired = True
            return True
        return bool((self.stop is not None and self.stop.is_set())
                    or (self.also is not None and self.also()))

    def message(self) -> str:
        """Why the work stopped."""
        if self.expired:
            return (f'deadline: stopped after {self.seconds:g} s (node parameter '
                    f'{self.parameter}); the prediction was within it, the machine was slower')
        return 'canceled'

class ConfigurationError(FfsmError, RuntimeError):
    """The operator's node configuration (parameters, scenario, model) cannot be used.

    :func:`spin` reports it as one line and exits with status 1 (no traceback).
    """


UNIQUE_NAME_WAIT_S = 2.0    # discovery time given to another node of the same name
UNIQUE_NAME_WAIT_ENV = 'FFSM_UNIQUE_NAME_WAIT_S'   # the operator's override (a slow network)


def unique_name_wait() -> float:
    """Seconds of discovery :func:`require_unique_name` waits (``FFSM_UNIQUE_NAME_WAIT_S``)."""
    import math
    import os

    raw = os.environ.get(UNIQUE_NAME_WAIT_ENV, '')
    try:
        value = float(raw) if raw else UNIQUE_NAME_WAIT_S
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and 0.0 <= value <= 600.0):
        raise ConfigurationError(f'{UNIQUE_NAME_WAIT_ENV}: seconds in [0, 600], got {raw!r}')
    return value


def require_unique_name(node: Any, wait: float | None = None) -> None:
    """Refuse to run beside another node of the same fully qualified name (issue #25, N8).

    Two nodes named ``/ffsm/analysis`` silently share (or take over) its services: the second
    one gives up instead, with a :class:`ConfigurationError` (one line, exit status 1).  The
    graph is watched for ``wait`` seconds of discovery (None: :func:`unique_name_wait`).
    """
    import time

    me = (node.get_namespace(), node.get_name())
    deadline = time.monotonic() + (unique_name_wait() if wait is None else wait)
    while True:
        same = [n for n in node.get_node_names_and_namespaces() if (n[1], n[0]) == me]
        if len(same) > 1:
            raise ConfigurationError(
                f'{node.get_fully_qualified_name()}: another node with this name is already on '
                'the graph (ROS_DOMAIN_ID ' + str(node.context.get_domain_id()) + '); stop it '
                'or start this one in another namespace (-r __ns:=/other)')
        if time.monotonic() >= deadline:
            return
        time.sleep(0.1)


def watch_graph(node: Any) -> Any:
    """Watch the graph for an impostor of ``node`` while it runs (issue #31, R5).

    Its fully qualified name and every service and action it serves (parameter services aside:
    a second node of the name doubles those) must stay unique; see :mod:`.graph_watch`.
    """
    from ffsm_analysis.nodes.graph_watch import GraphWatch

    name, ns = node.get_name(), node.get_namespace()
    own = f'{node.get_fully_qualified_name()}/'
    names = [s for s, _ in node.get_service_names_and_types_by_node(name, ns)
             if not s.startswith(own)]
    services = sorted({s for s in names if '/_action/' not in s})
    actions = sorted({s.split('/_action/')[0] for s in names if '/_action/' in s})
    node.graph_watch = GraphWatch(node, services, actions)
    return node.graph_watch


# Launch arguments that are not node parameters, and the parameter they become.
LAUNCH_ONLY = {'robot_description_file': 'robot_description (the launch argument '
                                         'robot_description_file:=PATH reads the file into it)'}


def undeclared_overrides(overrides: Any, declared: Any) -> list[str]:
    """One line per override that names no declared parameter, with the closest declared name.

    ``overrides``: the names given on the command line / in launch parameters; ``declared``:
    the node's parameter names.  A typo or a launch argument given to the node (``-p
    robot_description_file:=...``) used to be ignored without a word (issue #35, F11).
    """
    import difflib

    known = sorted(str(d) for d in declared)
    out = []
    for name in sorted(set(map(str, overrides)) - set(known)):
        hint = LAUNCH_ONLY.get(name) or next(iter(difflib.get_close_matches(name, known, 1,
                                                                            0.6)), '')
        out.append(f'parameter {name!r} is not a parameter of this node and is ignored'
                   + (f'; did you mean {hint}?' if hint else f' (known: {", ".join(known)})'))
    return out


def report_undeclared_overrides(node: Any) -> list[str]:
    """Log an error per undeclared parameter override of ``node`` (after its declarations)."""
    lines = undeclared_overrides(getattr(node, '_parameter_overrides', {}) or {},
                                 node._parameters)
    for line in lines:
        node.get_logger().error(line)
    return lines


def freeze_parameters(node: Any, live: dict[str, Callable[[Any], str]]) -> None:
    """Make every parameter of ``node`` read-only except ``live`` ones (issue #25, N5).

    A node reads most parameters once, at start-up: a later ``ros2 param set`` from any peer
    used to be accepted, reported back, and silently never applied.  Now such a change is
    refused (``Trying to set a read-only parameter``).  ``live`` maps the parameters the node
    does read at run time to a check returning '' (valid) or why not; invalid values are
    refused with that reason.  ``use_sim_time`` is frozen too (set it at launch).
    """
    from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult

    report_undeclared_overrides(node)
    for name, param in node._parameters.items():
        if name in live:            # use_sim_time too: a peer could stop the clock (#31)
            continue
        if node.describe_parameter(name).read_only:
            continue
        node.set_descriptor(name, ParameterDescriptor(
            name=name, type=param.type_.value, read_only=True,
            description=node.describe_parameter(name).description or 'set at start-up'))

    def check(params: list) -> Any:
        for p in params:
            if p.name in live:
                why = live[p.name](p.value)
                if why:
                    return SetParametersResult(successful=False, reason=f'{p.name}: {why}')
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(check)


def _ignore(signum: int, frame: Any) -> None:
    """Python-level SIGTERM handler: rclpy's own handler does the work and chains to it."""


def arm_hard_deadline() -> None:
    """End the process ``HARD_DEADLINE_S`` after the first SIGINT/SIGTERM, from a thread.

    rclpy's signal handlers end the spin by shutting the context down; should that never
    reach the executor (a shutdown racing a busy callback was seen to hang), nothing would end
    the process.  Python's C-level handler writes every signal that has a Python handler to the
    wakeup fd at once, independently of the main thread, and rclpy chains to the Python handlers
    installed before ``rclpy.init``: a daemon thread reading that fd starts the deadline.  Call
    from the main thread before ``rclpy.init``.
    """
    import os
    import signal
    import threading

    if signal.getsignal(signal.SIGTERM) in (signal.SIG_DFL, None):
        signal.signal(signal.SIGTERM, _ignore)
    r, w = os.pipe()
    os.set_blocking(w, False)
    signal.set_wakeup_fd(w, warn_on_full_buffer=False)

    def watch() -> None:
        import faulthandler

        os.read(r, 1)
        timer = threading.Timer(HARD_DEADLINE_S, lambda: os._exit(0))
        timer.daemon = True
        timer.start()
        # A backstop that needs no GIL: faulthandler's C watchdog thread prints every thread's
        # stack to stderr and _exits (status 1) should even that timer never run (a callback
        # holding the GIL in a C call); the stacks say where it was.
        try:
            faulthandler.dump_traceback_later(HARD_DEADLINE_S + BACKSTOP_S, exit=True)
        except (RuntimeError, ValueError, OSError):    # no usable stderr: the timer alone
            pass

    threading.Thread(target=watch, name='ffsm-signal-deadline', daemon=True).start()


def spin(make_node: Callable[[], Any], threads: int, args: list[str] | None = None) -> None:
    """Init rclpy, spin ``make_node()`` on a multi-threaded executor, shut down cleanly.

    SIGINT and SIGTERM (rclpy's handlers) end the spin; then the node's ``request_stop()`` (if
    any) makes running jobs stop within one evaluation, and a watchdog ends the process after
    ``GRACE_S`` seconds should a callback still be busy (worker processes exit with it), and
    :func:`arm_hard_deadline` ends it ``HARD_DEADLINE_S`` after the signal should the spin not
    return at all.
    A :class:`ConfigurationError` from ``make_node()`` (a scenario written for another joint
    count, an invalid spacecraft parameter, ...) is printed as one line and the process exits
    with status 1.
    Ctrl-C in a ``ros2 launch`` terminal interrupts a node twice (the terminal signals the whole
    process group, launch forwards SIGINT once more): further interrupts are ignored once the
    shutdown has begun, so that it completes and the node exits with status 0.
    """
    import os
    import signal
    import threading

    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

    arm_hard_deadline()
    rclpy.init(args=args)
    node = None
    executor = None
    failed = ''
    try:
        node = make_node()
        require_unique_name(node)
        watch_graph(node)
        executor = MultiThreadedExecutor(num_threads=threads)
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ConfigurationError as exc:
        failed = str(exc)
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if node is not None and getattr(node, 'graph_watch', None) is not None:
            node.graph_watch.stop()          # no graph query while the node is destroyed
        if node is not None and hasattr(node, 'request_stop'):
            node.request_stop()
        watchdog = threading.Timer(GRACE_S, lambda: os._exit(0))
        watchdog.daemon = True
        watchdog.start()
        if executor is not None:
            executor.shutdown(timeout_sec=GRACE_S)
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    if failed:
        import sys

        print(f'[ffsm] configuration error: {failed}', file=sys.stderr, flush=True)
        raise SystemExit(1)
