"""ROS 2 helpers every node shares: the sequence QoS, spinning with a deadline, the node main loop.

rclpy is imported here and in the *_node modules only; every other module is a pure library.
Topic names live in watschel_core.names (no rclpy), message conversion in watschel_core.messages.
"""
from __future__ import annotations

import signal
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions


def sequence_qos() -> QoSProfile:
    """Reliable + transient_local, depth 1: a late subscriber still gets the last sequence."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def spin_until(node, predicate, timeout: float, executor=None) -> bool:
    """Spin `node` until predicate() is true or `timeout` seconds pass; returns predicate()."""
    deadline = time.monotonic() + timeout
    while not predicate() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05, executor=executor)
    return predicate()


def _terminate(signum, frame):
    raise KeyboardInterrupt


def run_node(node_factory, args=None, poll: float = 0.1) -> int:
    """main() body shared by every Watschel node: init, spin, clean exit 0 on Ctrl-C and SIGTERM.

    rclpy's own signal handlers are off: a SIGTERM that lands while rcl_init is still creating the
    DDS participant could hang the process. A Python handler turns SIGTERM into KeyboardInterrupt, and
    spinning in `poll`-second slices lets it run within that time.
    """
    signal.signal(signal.SIGTERM, _terminate)
    node = None
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        node = node_factory()
        while rclpy.ok():
            rclpy.spin_once(node, timeout_sec=poll)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
