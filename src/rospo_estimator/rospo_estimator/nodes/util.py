"""What every rospo node shares: parameter declaration from dataclasses, the spin loop, shutdown."""
import dataclasses
import os
import signal

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.parameter import Parameter

from rospo_estimator.core.params import EstimatorParams


def declare_estimator_params(node, skip=("num_agents", "sample_time")) -> dict:
    """Every EstimatorParams field as a ROS parameter with the core's default; returns the values."""
    values = {}
    for f in dataclasses.fields(EstimatorParams):
        if f.name in skip:
            continue
        values[f.name] = node.declare_parameter(f.name, f.default).value
    return values


def required(node, name: str, kind: Parameter.Type):
    """A parameter without a default: one line, not a traceback, when it is missing or of the
    wrong type (rclpy 7.1.6 raises ParameterUninitializedException where older ones gave None)."""
    from rclpy.exceptions import InvalidParameterTypeException, ParameterUninitializedException
    try:
        node.declare_parameter(name, kind)
        value = node.get_parameter(name).value
    except ParameterUninitializedException:
        value = None
    except InvalidParameterTypeException as exc:
        raise SystemExit(f"{node.get_name()}: parameter '{name}' must be {kind.name.lower()} ({exc})") from None
    if value is None:
        raise SystemExit(f"{node.get_name()}: parameter '{name}' is required")
    return value


def parameter_from_args(args, name: str):
    """The value the command line gives a parameter (-p/--param name:=value, or a --params-file
    that names it), before any node exists: a node's name has to be chosen at its creation."""
    import yaml
    args = list(args or ())
    found = None
    for i, arg in enumerate(args[:-1]):
        nxt = args[i + 1]
        if arg in ("-p", "--param") and nxt.startswith(f"{name}:="):
            found = nxt.split(":=", 1)[1]
        elif arg == "--params-file":
            try:
                doc = yaml.safe_load(open(nxt)) or {}
            except (OSError, yaml.YAMLError):
                continue
            for node in doc.values() if isinstance(doc, dict) else ():
                params = (node or {}).get("ros__parameters") if isinstance(node, dict) else None
                if isinstance(params, dict) and name in params:
                    found = params[name]
    return found


# Fast DDS hands each publish to a thread of its own by default (ASYNCHRONOUS). Here, with
# messages of a few hundred bytes at 200-500 Hz, that hand-off is the cost: 6 robots at 200 Hz
# live took 1.91 of the 2 cores and estimated 96-97 % of the samples; SYNCHRONOUS, 1.73 and
# 99.1-99.7 % (two runs each, estimate_rate 50). A user's own setting is kept.
MIDDLEWARE_DEFAULTS = {"RMW_FASTRTPS_PUBLICATION_MODE": "SYNCHRONOUS"}


def middleware_defaults() -> None:
    """Before rclpy.init: the middleware settings rospo's rates need, where the user set none."""
    for name, value in MIDDLEWARE_DEFAULTS.items():
        os.environ.setdefault(name, value)


def fast_executor(node):
    """The events executor (several times faster per message than the default one), with
    `node` added; the single-threaded one where rclpy has none. Spin it with spin_once: its
    spin() hangs in these wheels."""
    try:
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
    except ImportError:
        from rclpy.executors import SingleThreadedExecutor
        executor = SingleThreadedExecutor()
    executor.add_node(node)
    return executor


def spin(node, on_idle=None) -> None:
    """Spin with the events executor's spin_once loop (its spin() hangs in these wheels)."""
    executor = fast_executor(node)
    try:
        while rclpy.ok() and not _STOP:
            executor.spin_once(timeout_sec=0.1)
            if on_idle is not None:
                on_idle()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()


_STOP = []


def _stop_once(signum, frame) -> None:
    """Ctrl-C (or SIGTERM) ends the spin loop at its next turn (within 0.1 s), rather than by an
    exception that could land inside a callback (and be logged there as its failure); a second
    one (ros2 launch passes SIGINT on after the terminal sent it) is ignored while the node closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _STOP.append(signum)


def _spin_profiled(node) -> None:
    """ROSPO_PROFILE=DIR: the spin under cProfile, written to DIR/<node name>.prof at the end
    (wall-clock times: on a full machine they include the time the process waited for a core;
    ROSPO_PROFILE_CLOCK=thread times the spinning thread's own CPU instead)."""
    import cProfile
    import time
    clock = time.thread_time if os.environ.get("ROSPO_PROFILE_CLOCK") == "thread" else time.perf_counter
    profile = cProfile.Profile(clock)
    profile.enable()
    try:
        spin(node)
    finally:
        profile.disable()
        profile.dump_stats(os.path.join(os.environ["ROSPO_PROFILE"], f"{node.get_name()}.prof"))


def run(make_node, argv=None) -> None:
    """Our own signal handling, not rclpy's: rclpy's shuts the context down at once, so the
    node's last log lines could not reach /rosout."""
    import sys
    from rclpy.signals import SignalHandlerOptions
    middleware_defaults()
    rclpy.init(args=argv if argv is not None else sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _stop_once)
    signal.signal(signal.SIGTERM, _stop_once)
    node = None
    try:
        node = make_node()
        if os.environ.get("ROSPO_PROFILE"):
            _spin_profiled(node)
        else:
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
