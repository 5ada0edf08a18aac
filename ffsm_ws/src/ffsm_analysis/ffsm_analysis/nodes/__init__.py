"""ROS 2 nodes of ffsm: thin layers that convert messages and call the core."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def spin(make_node: Callable[[], Any], threads: int, args: list[str] | None = None) -> None:
    """Init rclpy, spin ``make_node()`` on a multi-threaded executor, shut down cleanly.

    Ctrl-C in a ``ros2 launch`` terminal interrupts a node twice (the terminal signals the whole
    process group, launch forwards SIGINT once more): further interrupts are ignored once the
    shutdown has begun, so that it completes and the node exits with status 0.
    """
    import signal

    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        executor = MultiThreadedExecutor(num_threads=threads)
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
