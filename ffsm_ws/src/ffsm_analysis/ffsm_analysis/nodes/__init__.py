"""ROS 2 nodes of ffsm: thin layers that convert messages and call the core."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

GRACE_S = 3.0


def spin(make_node: Callable[[], Any], threads: int, args: list[str] | None = None) -> None:
    """Init rclpy, spin ``make_node()`` on a multi-threaded executor, shut down cleanly.

    SIGINT and SIGTERM (rclpy's handlers) end the spin; then the node's ``request_stop()`` (if
    any) makes running jobs stop within one evaluation, and a watchdog ends the process after
    ``GRACE_S`` seconds should a callback still be busy (worker processes exit with it).
    Ctrl-C in a ``ros2 launch`` terminal interrupts a node twice (the terminal signals the whole
    process group, launch forwards SIGINT once more): further interrupts are ignored once the
    shutdown has begun, so that it completes and the node exits with status 0.
    """
    import os
    import signal
    import threading

    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

    rclpy.init(args=args)
    node = None
    executor = None
    try:
        node = make_node()
        executor = MultiThreadedExecutor(num_threads=threads)
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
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
