"""What every rospo node shares: parameter declaration from dataclasses, the spin loop, shutdown."""
import dataclasses
import signal

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.parameter import Parameter

from .core.params import EstimatorParams


def declare_estimator_params(node, skip=("num_agents", "sample_time")) -> dict:
    """Every EstimatorParams field as a ROS parameter with the core's default; returns the values."""
    values = {}
    for f in dataclasses.fields(EstimatorParams):
        if f.name in skip:
            continue
        values[f.name] = node.declare_parameter(f.name, f.default).value
    return values


def required(node, name: str, kind: Parameter.Type):
    node.declare_parameter(name, kind)
    value = node.get_parameter(name).value
    if value is None:
        raise SystemExit(f"{node.get_name()}: parameter '{name}' is required")
    return value


def spin(node, on_idle=None) -> None:
    """Spin with the events executor's spin_once loop (its spin() hangs in these wheels)."""
    try:
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
    except ImportError:
        from rclpy.executors import SingleThreadedExecutor
        executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
            if on_idle is not None:
                on_idle()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()


def run(make_node, argv=None) -> None:
    rclpy.init(args=argv)
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    node = None
    try:
        node = make_node()
        spin(node)
    except SystemExit as exc:
        if exc.code not in (None, 0):
            print(exc.code if isinstance(exc.code, str) else f"exit {exc.code}", flush=True)
            raise SystemExit(2) from None
    finally:
        if node is not None:
            if hasattr(node, "close"):
                node.close()
            node.destroy_node()
        rclpy.try_shutdown()
