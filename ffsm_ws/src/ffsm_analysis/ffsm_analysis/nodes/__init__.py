"""ROS 2 nodes of ffsm: thin layers that convert messages and call the core."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def spin(make_node: Callable[[], Any], threads: int, args: list[str] | None = None) -> None:
    """Init rclpy, spin ``make_node()`` on a multi-threaded executor, shut down cleanly."""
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
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
