"""metrics.json and plots of a run: estimates per agent against the truth or the references of thesis 3.4."""
import json
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from rospo_estimator.io import bags
from rospo_estimator.core.messages import Estimate
from rospo_estimator.evaluation import Reference
from rospo_estimator.scoring import ReferenceRow, RunScorer

QUANTITIES = ("mass", "inertia", "z_c", "z_i", "omega", "v_c")


TRUTH_KEYS = ("stamps_ns", "v_c", "omega", "z_i", "z_c", "mass", "inertia")


class TruthError(ValueError):
    """A truth file that rospo cannot score against."""


def check_truth_file(path) -> None:
    """One-line errors for a truth.npz of another format, before any run starts (from the
    arrays' headers: nothing is loaded)."""
    from rospo_estimator.io import truth as truth_io
    try:
        shapes = truth_io.shapes(path)
        missing = [k for k in TRUTH_KEYS if k not in shapes]
        if missing:
            raise TruthError(f"{path}: not a rospo truth file (lacks {', '.join(missing)})")
        n = shapes["stamps_ns"][0] if shapes["stamps_ns"] else 0
        if (len(shapes["z_i"]) != 3 or shapes["z_i"][0] != n or shapes["z_c"] != (n, 2) or shapes["v_c"] != (n, 2)
                or shapes["omega"] != (n,)):
            raise TruthError(f"{path}: not a rospo truth file (z_i must be (N, n, 2), z_c and v_c (N, 2), "
                             f"omega (N,), N = {n} stamps)")
    except TruthError:
        raise
    except Exception as exc:                 # not an npz at all, truncated, pickled objects ...
        raise TruthError(f"{path}: not a readable truth file ({type(exc).__name__}: {exc})") from None


class TruthJoin:
    """truth.npz rows at the experiment's stamps, streamed (the truth may hold more stamps)."""

    def __init__(self, path, agents):
        from rospo_estimator.io import truth as truth_io
        self.path, self.agents = path, list(agents)
        self._rows = truth_io.rows(path)
        self._row = next(self._rows, None)
        consts = truth_io.scalars(path)
        self.mass, self.inertia = consts["mass"], consts["inertia"]

    def at(self, stamp: int) -> ReferenceRow:
        while self._row is not None and self._row[0] < stamp:
            self._row = next(self._rows, None)
        if self._row is None or self._row[0] != stamp:
            raise ValueError(f"{self.path}: truth stamps do not cover the experiment's stamps")
        _, v_c, omega, z_i, z_c = self._row
        return ReferenceRow(z_c=(float(z_c[0]), float(z_c[1])),
                            z_i={a: (float(z_i[a - 1, 0]), float(z_i[a - 1, 1])) for a in self.agents},
                            omega=omega, v_c=(float(v_c[0]), float(v_c[1])))


def mocap_row(sample, agents) -> ReferenceRow:
    """Thesis 3.4 for one sample: z_i and z_C from the motion-capture poses, omega and v_C
    from the platform twist."""
    positions = np.array(sample.turret_positions)
    centroid = positions.mean(axis=0)
    px, py = sample.platform_position
    vx, vy, omega = sample.platform_twist
    return ReferenceRow(z_c=(float(centroid[0] - px), float(centroid[1] - py)),
                        z_i={a: (float(positions[a - 1, 0] - centroid[0]), float(positions[a - 1, 1] - centroid[1]))
                             for a in agents},
                        omega=omega, v_c=(vx, vy))


def estimate_streams(path, agents) -> dict[int, Iterator[Estimate]]:
    """Each agent's estimates from a run's bag, in stamp order, one reader per agent."""
    return {a: (bags.estimate_from_msg(m) for _, _, m in bags.read_messages(path, {f"/agent_{a}/estimate"}))
            for a in agents}


class StreamAligner:
    """Per sample stamp, each agent's estimate of that stamp (None if it published none)."""

    def __init__(self, streams: dict[int, Iterator[Estimate]]):
        self.streams = streams
        self.heads = {a: next(it, None) for a, it in streams.items()}

    def at(self, stamp: int) -> dict[int, Estimate | None]:
        out = {}
        for a, it in self.streams.items():
            head = self.heads[a]
            while head is not None and head.stamp_ns < stamp:
                head = next(it, None)
            self.heads[a] = head
            out[a] = head if head is not None and head.stamp_ns == stamp else None
        return out


def score_run(bag, platform, graph, scorer: RunScorer, reference, estimates_at) -> None:
    """Stream the bag's samples into the scorer: estimates_at(sample) gives each agent's
    estimate of that sample, reference(sample) what it is scored against."""
    from rospo_estimator.io.experiment import iter_experiment
    first = None
    try:
        for sample in iter_experiment(bag, platform, graph):
            first = sample.stamp_ns if first is None else first
            scorer.add((sample.stamp_ns - first) * 1e-9, estimates_at(sample), reference(sample))
    except ValueError as exc:                # truth stamps that do not cover the bag's
        from rospo_estimator.cli.common import _fail
        _fail(str(exc))


def write_run(scorer: RunScorer, out_dir, extra=None, plots=True) -> dict:
    """metrics.json (and plots) of a scored run."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    metrics = scorer.metrics()
    if extra:
        metrics.update(extra)
    (out / "metrics.json").write_text(json.dumps(_clean(metrics), indent=2) + "\n")
    if plots:
        columns, ref = scorer.plot_data()
        _plots(columns, ref, out)
    return metrics


def write_estimates(path, per_agent: dict[int, list[Estimate]]) -> None:
    rows = sorted((e.stamp_ns, a, e) for a, es in per_agent.items() for e in es)
    with bags.BagWriter(path, compress=True) as w:
        for stamp, a, e in rows:
            w.write(f"/agent_{a}/estimate", bags.LOAD_ESTIMATE, bags.estimate_message(e), stamp)


def read_estimates(path) -> dict[int, list[Estimate]]:
    out: dict[int, list[Estimate]] = {}
    for topic, _, m in bags.read_messages(path):
        if not topic.endswith("/estimate"):
            continue
        e = bags.estimate_from_msg(m)
        out.setdefault(m.agent_id, []).append(e)
    return out


def _clean(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_clean(v) for v in value]
    return value


def _scale_to_settled(ax, t: np.ndarray, series: np.ndarray) -> None:
    """Scale the axis to the last two thirds of the run, so that a start-up transient does not
    flatten the settled curve; what falls outside is clipped, and the axis says so."""
    tail = series[:, len(t) // 3:]
    tail = tail[np.isfinite(tail)]
    if tail.size == 0:
        return
    lo, hi = np.percentile(tail, [0.5, 99.5])
    for ln in ax.get_lines():
        if ln.get_linestyle() != "--":       # the references: always in view
            continue
        yd = np.asarray(ln.get_ydata(), dtype=float)[len(t) // 3:]
        yd = yd[np.isfinite(yd)]
        if yd.size:
            lo, hi = min(lo, yd.min()), max(hi, yd.max())
    margin = 0.15 * (hi - lo) if hi > lo else max(abs(hi), 1e-3) * 0.05
    lo, hi = lo - margin, hi + margin
    every = series[np.isfinite(series)]
    if every.size and (every.min() < lo or every.max() > hi):
        ax.set_ylim(lo, hi)
        ax.text(0.01, 0.03, "start-up transient clipped", transform=ax.transAxes, fontsize=7, va="bottom",
                color="0.4")


def _plots(columns, ref: Reference, out: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    titles = {"mass": ("mass [kg]", "thesis fig. 5.15"), "inertia": ("inertia [kg m²]", "thesis fig. 5.6"),
              "z_c": ("z_C [m]", "thesis fig. 5.5"), "z_i": ("z_i [m]", "thesis fig. 4.5"),
              "omega": ("ω [rad/s]", "thesis fig. 4.7"), "v_c": ("v_C [m/s]", "thesis fig. 5.14")}
    for name, (label, figure) in titles.items():
        vector = name in ("z_c", "z_i", "v_c")
        rows = 2 if vector else 1
        fig, axes = plt.subplots(rows, 1, figsize=(9, 3.2 * rows), sharex=True, squeeze=False)
        for axis in range(rows):
            ax = axes[axis][0]
            shown = []
            for a, cols in sorted(columns.items()):
                y = cols[name][:, axis] if vector else cols[name]
                line, = ax.plot(ref.t, y, lw=0.8, label=f"agent {a}")
                shown.append(y)
                std = cols.get(f"{name}_std")
                if std is not None and len(shown) == 1:      # the estimator's own band, first agent
                    ax.fill_between(ref.t, y - 2 * std, y + 2 * std, color=line.get_color(), alpha=0.15, lw=0,
                                    label=f"agent {a} ± 2σ (its own uncertainty)")
            if name == "z_i":
                for a in sorted(columns):
                    ax.plot(ref.t, ref.z_i[a][:, axis], "k--", lw=0.6)
            else:
                target = getattr(ref, name)
                target = np.full_like(ref.t, target) if np.ndim(target) == 0 else target
                ax.plot(ref.t, target[:, axis] if vector else target, "k--", lw=1.0, label="reference")
            ax.set_ylabel(label + ((" x", " y")[axis] if vector else ""))
            ax.grid(alpha=0.3)
            _scale_to_settled(ax, ref.t, np.array(shown))
        axes[0][0].set_title(f"{name}: every agent against its reference ({figure})")
        axes[0][0].legend(loc="best", fontsize=7, ncol=3)
        axes[-1][0].set_xlabel("time [s]")
        fig.tight_layout()
        fig.savefig(out / f"{name}.png", dpi=90)
        plt.close(fig)


def summary_table(metrics: dict) -> str:
    lines = [f"{'agent':>5} {'mass err':>9} {'J err':>8} {'z_C err':>8} {'z_i rms':>8} {'ω rms':>8} {'v_C rms':>10}"]
    for a, m in metrics["agents"].items():
        def pct(q):
            v = m[q]["final_error"]
            return f"{100 * v:7.2f}%" if v is not None and math.isfinite(v) else "     n/a"

        def cm(q, key="final_error", unit="cm"):
            v = m[q][key]
            return f"{100 * v:6.2f}{unit}" if v is not None and math.isfinite(v) else "     n/a"

        om = m["omega"]["rms_error_last_third"]
        oms = f"{om:8.4f}" if om is not None and math.isfinite(om) else "     n/a"
        lines.append(f"{a:>5} {pct('mass'):>9} {pct('inertia'):>8} {cm('z_c'):>8} "
                     f"{cm('z_i', 'rms_error_last_third'):>8} {oms:>8} {cm('v_c', 'rms_error_last_third', 'cm/s'):>8}")
    return "\n".join(lines)
