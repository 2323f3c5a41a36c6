"""ROS 2 helpers every node shares: the sequence QoS, spinning with a deadline, the node main loop,
checked parameters.

rclpy is imported here and in the *_node modules only; every other module is a pure library.
Topic names live in watschel_core.names (no rclpy), message conversion in watschel_core.messages.
"""
from __future__ import annotations

import signal
import sys
import time

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from .bag import offered_qos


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


_STOP = []   # a SIGTERM came: run_node's loop ends even where its KeyboardInterrupt was swallowed


def _terminate(signum, frame):
    _STOP.append(signum)
    raise KeyboardInterrupt


def run_node(node_factory, args=None, poll: float = 0.1, name: str | None = None) -> int:
    """main() body shared by every Watschel node: init, spin, clean exit 0 on Ctrl-C and SIGTERM.

    rclpy's own signal handlers are off: a SIGTERM that lands while rcl_init is still creating the
    DDS participant could hang the process. A Python handler turns SIGTERM into KeyboardInterrupt, and
    spinning in `poll`-second slices lets it run within that time; it also leaves a flag the loop checks,
    so a KeyboardInterrupt that lands in code that catches it (inside rclpy's executor) still ends the node.
    A bad start configuration (a ValueError from the factory: a parameter outside its range, a bad
    config file; rclpy's ParameterException for a statically typed parameter given another type) or a
    command line rcl cannot parse is one line on stderr, `<name>: error: <reason>`, and exit status 2.
    """
    _STOP.clear()
    signal.signal(signal.SIGTERM, _terminate)
    node = None
    name = name or getattr(node_factory, "__name__", "node")
    try:
        try:
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
            node = node_factory()
        except (ValueError, ParameterException, rclpy_implementation.RCLError) as e:
            print(f"{name}: error: {' '.join(str(e).split())}", file=sys.stderr)
            return 2
        while rclpy.ok() and not _STOP:
            rclpy.spin_once(node, timeout_sec=poll)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def declare_checked(node, defaults: dict, descriptions: dict | None = None) -> None:
    """Declare parameters whose type and range the node checks itself (dynamic typing).

    rclpy would refuse `-p t_sup:=1` for a double parameter (an integer literal) and type-check
    runtime changes with a reason that names only types; with dynamic typing every value reaches
    the node's own check (watschel_core.numbers.number()), which accepts an integer where a float is
    meant and refuses NaN, inf and values outside the range, naming the parameter and the range.
    A default of None declares the parameter unset.
    """
    for pname, default in defaults.items():
        text = (descriptions or {}).get(pname, "")
        node.declare_parameter(pname, default, ParameterDescriptor(description=text, dynamic_typing=True))


def parameter_values(node, names, changes: dict | None = None) -> dict:
    """{name: value} of declared parameters, `changes` applied over them; arrays as lists."""
    values = {n: node.get_parameter(n).value for n in names}
    values.update(changes or {})
    return {k: (list(v) if not isinstance(v, (str, int, float, bool, type(None))) else v)
            for k, v in values.items()}


def guard_parameters(node, names, check, apply) -> None:
    """Check every runtime change of the parameters `names` before it is taken, then apply it.

    check(values) gets all of `names` with the change applied and returns the state to apply, or raises
    ValueError (or ArithmeticError) to refuse: the change is not taken, the parameters keep their old
    values, the node logs the rejection and the reason goes back to the caller (SetParameters result).
    apply(state) runs once the change is taken. Unsetting a parameter (type NOT_SET) is refused.
    """
    names = tuple(names)
    pending = []

    def on_set(parameters):
        mine = [p for p in parameters if p.name in names]
        if not mine:
            return SetParametersResult(successful=True)
        changes = {p.name: p.value for p in mine}
        try:
            unset = [p.name for p in mine if p.type_ == p.Type.NOT_SET]
            if unset:
                raise ValueError(f"parameter(s) {unset} cannot be unset")
            state = check(parameter_values(node, names, changes))
        except (ValueError, ArithmeticError) as e:
            reason = " ".join(str(e).split()) or type(e).__name__
            old = ", ".join(f"{n} = {node.get_parameter(n).value!r}" for n in changes)
            node.get_logger().error(f"rejected parameter change {changes}: {reason}; keeping {old}")
            return SetParametersResult(successful=False, reason=reason)
        pending[:] = [state]
        return SetParametersResult(successful=True)

    def after_set(parameters):
        if pending and any(p.name in names for p in parameters):
            apply(pending.pop())

    node.add_on_set_parameters_callback(on_set)
    node.add_post_set_parameters_callback(after_set)


def bag_qos(profile):
    """An rclpy QoSProfile as the offered profile a bag records (watschel_core.bag.offered_qos)."""
    durable = "transient_local" if profile.durability == DurabilityPolicy.TRANSIENT_LOCAL else "volatile"
    reliable = "best_effort" if profile.reliability == ReliabilityPolicy.BEST_EFFORT else "reliable"
    return offered_qos(profile.depth, reliable, durable)


def record_topics(node, recorder, topics: dict, qos: dict | None = None) -> list:
    """Raw subscriptions that feed a watschel_core.bag.BagRecorder: the bytes as they came over the wire.

    topics: {topic: message class}; a topic whose name is relative resolves in the node's namespace
    and is recorded under its full name. qos: {topic: QoSProfile} where the default (depth 10,
    volatile) does not match the publisher, e.g. sequence_qos() for latched topics. Messages are
    stamped with the node clock's time in nanoseconds; the recorder reaching its bound is logged once.
    Returns the subscriptions (keep them).
    """
    subs, told = [], []
    for topic, msg_type in topics.items():
        full = node.resolve_topic_name(topic)
        module, name = msg_type.__module__.split(".")[0], msg_type.__name__
        profile = (qos or {}).get(topic)
        recorder.add(full, f"{module}/msg/{name}", None if profile is None else bag_qos(profile))

        def on_raw(data, full=full):
            if not recorder.write(full, data, node.get_clock().now().nanoseconds) and not told:
                told.append(True)
                node.get_logger().warning(f"recording stopped, {recorder.stopped or 'bag closed'}: {recorder.summary()}")

        subs.append(node.create_subscription(msg_type, topic, on_raw, (qos or {}).get(topic, 10), raw=True))
    return subs
