"""Judge the estimator over the randomized family of experiments: distributions, not one run.

Prints, per class (noise-free, lab noise, heavy noise) and per factor (friction, graph, rate,
operator), the median, p95 and worst of the last-third error of m, J and z_C (worst agent), the
share within the targets, divergences, converged-but-wrong claims, runs that published any value
off by more than the lab targets (and of those, by more than three of their own standard
deviations: overconfident), settling times, and the ratio of the decentralized median error
to the centralized oracle's. Timing and figures only, no asserts.
"""
import argparse
import json
import math
import multiprocessing
import sys
import time

import numpy as np

from rospo_estimator.sim.generator import NOISE_CLASSES, scenario
from rospo_estimator.sim.judge import TARGETS, judge

QUANTITIES = ("mass", "inertia", "z_c")


def _one(job):
    seed, noise, params = job
    t0 = time.perf_counter()
    out = judge(scenario(seed, noise=noise), **params)
    out["wall_s"] = time.perf_counter() - t0
    return out


def _fmt(q, v):
    if v is None or not math.isfinite(v):
        return "    n/a"
    return f"{100 * v:6.2f}%" if q != "z_c" else f"{100 * v:5.2f}cm"


def summarize(rows, label) -> list[str]:
    lines = []
    if not rows:
        return lines
    counts = len(rows)
    cells = []
    for q in QUANTITIES:
        errs = np.array([r[q]["rms_last_third"] for r in rows], dtype=float)
        errs_fail = np.where(np.isfinite(errs), errs, np.inf)     # a run that never vouched fails
        shown = errs[np.isfinite(errs)]
        inside = np.mean([r[q]["within_target"] for r in rows])
        # The median counts a NaN run as a failure; p95 and worst are over the runs with a
        # value (with NaN as infinite they would say nothing but n/a).
        p95, worst = (np.percentile(shown, 95), np.max(shown)) if shown.size else (None, None)
        cells.append(f"{q}: med {_fmt(q, np.median(errs_fail))} p95 {_fmt(q, p95)} worst {_fmt(q, worst)} "
                     f"(NaN in {counts - shown.size}) "
                     f"in-target {100 * inside:5.1f}%")
    div = sum(any(r[q]["diverged"] for q in QUANTITIES) for r in rows)
    wrong = sum(any(r[q]["converged_wrong"] for q in QUANTITIES) for r in rows)
    published = sum(any(r[q].get("published_wrong", 0) for q in QUANTITIES) for r in rows)
    overconfident = sum(any(r[q].get("published_overconfident", 0) for q in QUANTITIES) for r in rows)
    all_in = np.mean([all(r[q]["within_target"] for q in QUANTITIES) for r in rows])
    lines.append(f"{label:28s} runs {counts:3d}  all-in-target {100 * all_in:5.1f}%  diverged {div}  "
                 f"converged-wrong {wrong}  published-wrong {published} (beyond 3 std {overconfident})")
    lines += [f"{'':30s}{c}" for c in cells]
    ratios = []
    for q in QUANTITIES:
        dec = np.median([r[q]["rms_last_third"] if math.isfinite(r[q]["rms_last_third"]) else np.inf for r in rows])
        ora = np.median([r["oracle"][q] for r in rows])
        causal = [r["oracle_causal"][q] for r in rows if "oracle_causal" in r]     # (older JSON: none)
        causal = np.median(causal) if causal else math.nan
        settle = [r[q]["settle_s"] for r in rows if math.isfinite(r[q]["settle_s"])]
        honesty = [r[q].get("error_per_std", math.nan) for r in rows]
        honesty = [h for h in honesty if math.isfinite(h)]
        ratios.append(f"{q}: oracle med {_fmt(q, ora)}, ratio {dec / ora if ora > 0 else math.inf:5.2f} "
                      f"(causal oracle {dec / causal if causal > 0 else math.nan:4.2f}), "
                      f"settle med {np.median(settle) if settle else math.nan:5.1f}s, "
                      f"|err|/std med {np.median(honesty) if honesty else math.nan:4.2f}")
    lines.append(f"{'':30s}" + "; ".join(ratios))
    return lines


def run(args) -> list[dict]:
    from rospo_estimator.io.params import parse_overrides
    params = parse_overrides(args.param)
    jobs = [(args.first_seed + k, noise, params) for noise in args.noise.split(",") for k in range(args.count)]
    t0 = time.perf_counter()
    rows = []
    with multiprocessing.Pool(args.jobs) as pool:
        for i, r in enumerate(pool.imap_unordered(_one, jobs), 1):
            rows.append(r)
            print(f"\r{i}/{len(jobs)} runs, {time.perf_counter() - t0:.0f} s", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--count", type=int, default=200, help="experiments per noise class")
    parser.add_argument("--first-seed", type=int, default=1000)
    parser.add_argument("--noise", default=",".join(NOISE_CLASSES))
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", help="write every run's scores here")
    parser.add_argument("--param", action="append", default=[], metavar="NAME=VALUE")
    parser.add_argument("--summarize", metavar="JSON", help="print the summary of an earlier --json; run nothing")
    args = parser.parse_args()
    t0 = time.perf_counter()
    if args.summarize:
        with open(args.summarize) as f:
            rows = json.load(f)
        seeds = sorted({r["seed"] for r in rows})
        args.noise = ",".join(n for n in NOISE_CLASSES if any(r["noise"] == n for r in rows))
        args.first_seed, args.count = seeds[0], seeds[-1] - seeds[0] + 1
    else:
        rows = run(args)
    if args.json and not args.summarize:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1, default=float)
    print(f"{len(rows)} experiments of 90 s, lockstep, seeds {args.first_seed}..{args.first_seed + args.count - 1} "
          f"per noise class; last-third RMS error of the worst agent; targets m, J, z_C: "
          + ", ".join(f"{k} {100 * v[0]:g} %/{100 * v[2]:g} cm" for k, v in TARGETS.items() if k != "heavy"))
    for noise in args.noise.split(","):
        sub = [r for r in rows if r["noise"] == noise]
        print()
        for line in summarize(sub, f"noise {noise}"):
            print(line)
        for factor in ("friction", "graph", "operator", "rate_hz"):
            for value in sorted({r[factor] for r in sub}):
                for line in summarize([r for r in sub if r[factor] == value], f"  {factor} {value}")[:1]:
                    print(line)
    print(f"\nwall time {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
