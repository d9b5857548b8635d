"""What the commands share: one-line failures, the checked set-up of an experiment, the
reference it is scored against, the estimator parameters."""
import math
import sys
from pathlib import Path
from typing import NoReturn


def _fail(message: str) -> NoReturn:
    print(f"rospo: {message}", file=sys.stderr)
    raise SystemExit(2)


def load_setup(bag, platform_path, graph_path):
    from rospo_estimator.io.experiment import ExperimentError, check_bag
    from rospo_estimator.io.files import ConfigError, load_graph, load_platform
    try:
        platform = load_platform(platform_path)
        graph = load_graph(graph_path)
        if sorted(graph.agents) != list(range(1, len(platform.turrets) + 1)):
            raise ConfigError(f"{graph_path}: agents {list(graph.agents)} do not match the "
                              f"{len(platform.turrets)} turrets of {platform_path} (agent k drives turret k)")
        check_bag(bag, platform)
    except (ConfigError, ExperimentError) as exc:
        _fail(str(exc))
    return platform, graph


def truth_path(bag, truth=None) -> Path | None:
    """The truth file a run will be scored against, checked before the run starts."""
    from rospo_estimator.cli.report import TruthError, check_truth_file
    path = Path(truth) if truth else Path(bag).parent / "truth.npz"
    if not path.exists():
        if truth:
            _fail(f"{path}: no such truth file")
        return None
    try:
        check_truth_file(path)
    except TruthError as exc:
        _fail(f"{exc} (move it away, or pass --truth with a simulator truth.npz)")
    return path


def reference_stream(bag, platform, agents, truth=None):
    """What each sample is scored against, one row at a time: (row of an ExperimentSample,
    m, J, a description). The simulator's truth beside the bag if there is one, else the motion
    capture and the platform file (thesis 3.4)."""
    from rospo_estimator.cli.report import TruthJoin, mocap_row
    path = truth_path(bag, truth)
    if path is not None:
        join = TruthJoin(path, agents)
        return (lambda sample: join.at(sample.stamp_ns)), join.mass, join.inertia, f"simulator truth {path}"
    mass = math.nan if platform.reference_mass is None else platform.reference_mass
    inertia = math.nan if platform.reference_inertia is None else platform.reference_inertia
    return ((lambda sample: mocap_row(sample, agents)), mass, inertia,
            "motion-capture poses and platform file (thesis 3.4)")


def experiment_timing(bag, platform):
    """(samples in the bag, sample time s), from its metadata and first stamps."""
    from rospo_estimator.io.experiment import ExperimentError, grid_count, sample_time
    try:
        return grid_count(bag, platform), sample_time(bag, platform)
    except ExperimentError as exc:
        _fail(str(exc))


def estimator_params(args, num_agents: int, sample_time: float, agent: int | None = None, params_file=None):
    """The estimator's parameters: the params file's sections for every node (or, given
    `agent`, those its node /agent_<agent> reads, its own too), then --param on top.
    params_file: args.params read already (a ParamsFile), to read it once for many agents."""
    from rospo_estimator.core.params import EstimatorParams
    from rospo_estimator.io.params import params_file_overrides, parse_overrides
    try:
        node = "/**" if agent is None else f"/agent_{agent}"
        source = params_file if params_file is not None else args.params
        overrides = params_file_overrides(source, node) if source else {}
        overrides.update(parse_overrides(args.param))
        return EstimatorParams(num_agents=num_agents, sample_time=sample_time, **overrides)
    except (ValueError, TypeError, OSError) as exc:
        _fail(str(exc))


def agent_params(args, agents, sample_time: float) -> dict:
    """Per agent, its parameters where they differ from the team's (estimator_params): the
    params file's section for that agent's node."""
    import sys

    from rospo_estimator.io.params import ParamsFile, undeclared_in_agent_sections
    try:
        params_file = ParamsFile(args.params) if args.params else None
    except (ValueError, OSError) as exc:
        _fail(str(exc))
    team = estimator_params(args, len(agents), sample_time, params_file=params_file)
    own = {a: estimator_params(args, len(agents), sample_time, a, params_file) for a in agents}
    for line in undeclared_in_agent_sections(params_file, agents) if params_file else ():
        print(f"rospo: warning: {line}", file=sys.stderr)
    return {a: p for a, p in own.items() if p != team}
