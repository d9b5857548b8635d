"""The closed loop over the randomized family: how the law on the estimates tracks, beside the
same law fed the truth. Figures only, no asserts.

Classes: noise-free; lab noise with friction (a member drawn without friction gets viscous
plus Coulomb); off-centre CoM (lab noise, members whose CoM sits 15 cm or more from the contact
centroid). Each run: closed_loop.closed_loop_run and known_parameter_run on the same plant,
RMS of v_C and omega against the reference over the last third, the time the robots switched
from exciting to the law, and the ratio to the known-parameter controller.
"""
import argparse
import dataclasses
import json
import math
import multiprocessing
import time

import numpy as np

from rospo_estimator import closed_loop as cl
from rospo_estimator.core.control import ControlParams
from rospo_estimator.sim.generator import scenario
from rospo_estimator.sim.scenario import SCENARIOS


def member(cls: str, seed: int):
    if cls == "bundled":
        return SCENARIOS[("rospo_ideal", "rospo_noisy", "rospo_payload")[seed % 3]]
    if cls == "noise-free":
        return scenario(seed, noise="none")
    sc = scenario(seed, noise="lab")
    if cls == "lab+friction" and sc.friction.label == "none":
        sc = scenario(seed, noise="lab", friction="viscous_coulomb")
    return sc


def seeds_for(cls: str, first: int, count: int):
    out, seed = [], first
    while len(out) < count:
        if cls != "off-centre" or scenario(seed, noise="lab").com_offset >= 0.15:
            out.append(seed)
        seed += 1
    return out


def one(job):
    cls, seed, duration, params = job
    sc = member(cls, seed).with_(duration=duration)
    control = dataclasses.replace(cl.excitation_for(sc, cl.limits_for(sc)["rotor_speed_max"]), **params)
    t0 = time.perf_counter()
    rec = cl.closed_loop_run(sc, control=control)
    known = cl.known_parameter_run(sc, control=control)
    exact = cl.known_parameter_run(sc, control=control, friction="exact")
    switched = list(rec.switched_at.values())
    v, w = rec.rms()
    v0, w0 = known.rms()
    v1, w1 = exact.rms()
    return {"class": cls, "seed": seed, "scenario": sc.name, "robots": sc.num_turrets, "rate_hz": sc.rate_hz,
            "mass": sc.mass, "friction": sc.friction.label, "com_offset": sc.com_offset,
            "switched_at": max(switched) if all(s is not None for s in switched) else None,
            "v_rms": v, "w_rms": w, "v_known": v0, "w_known": w0, "v_exact": v1, "w_exact": w1, "saturated": rec.saturated_fraction,
            "wall_s": time.perf_counter() - t0}


def _dist(values):
    a = np.asarray([x for x in values if x is not None and math.isfinite(x)])
    if not len(a):
        return "-"
    return f"median {np.median(a):.4f}  p95 {np.percentile(a, 95):.4f}  worst {a.max():.4f}"


def _ratio(rows, axis: str) -> str:
    if not rows:
        return "-"
    return f"{np.median([r[axis + '_rms'] for r in rows]) / np.median([r[axis + '_known'] for r in rows]):.2f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--count", type=int, default=10, help="runs per class")
    ap.add_argument("--first-seed", type=int, default=7000)
    ap.add_argument("--duration", type=float, default=200.0)
    ap.add_argument("--classes", default="noise-free,lab+friction,off-centre")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                    help="a ControlParams field for every run, e.g. observer_velocity=2 (repeatable)")
    args = ap.parse_args()
    params = {}
    for item in args.param:
        name, _, value = item.partition("=")
        if name not in {f.name for f in dataclasses.fields(ControlParams)}:
            ap.error(f"--param {item}: no ControlParams field {name!r}")
        params[name] = type(getattr(ControlParams(), name))(value) if value not in ("true", "false") else value == "true"
    jobs = [(c, s, args.duration, params) for c in args.classes.split(",") for s in seeds_for(c, args.first_seed, args.count)]
    rows = []
    with multiprocessing.Pool(args.jobs) as pool:
        for r in pool.imap(one, jobs):
            rows.append(r)
            sw = "never" if r["switched_at"] is None else f"{r['switched_at']:5.1f} s"
            print(f"{r['class']:12s} {r['scenario']:>13s} n={r['robots']:2d} {r['rate_hz']:4.0f} Hz {r['mass']:5.1f} kg "
                  f"{r['friction']:15s} switch {sw:>7s}  v {r['v_rms']:.4f} ({r['v_known']:.4f})  "
                  f"w {r['w_rms']:.4f} ({r['w_known']:.4f})  exact-friction v {r['v_exact']:.4f} w {r['w_exact']:.4f}",
                  flush=True)
    for c in args.classes.split(","):
        got = [r for r in rows if r["class"] == c]
        ok = [r for r in got if r["switched_at"] is not None]
        print(f"\n{c}: {len(ok)} of {len(got)} runs switched to the law within the first 60 % "
              f"({sum(1 for r in ok if r['switched_at'] < 0.6 * args.duration)}) ; of those:")
        print(f"  v_C rms   {_dist(r['v_rms'] for r in ok)}   (known {_dist(r['v_known'] for r in ok)})")
        print(f"  omega rms {_dist(r['w_rms'] for r in ok)}   (known {_dist(r['w_known'] for r in ok)})")
        print(f"  ratio v   {_dist(r['v_rms'] / r['v_known'] for r in ok)}   ratio of medians {_ratio(ok, 'v')}")
        print(f"  ratio w   {_dist(r['w_rms'] / r['w_known'] for r in ok)}   ratio of medians {_ratio(ok, 'w')}")
        print(f"  exact-friction controller: v {_dist(r['v_exact'] for r in ok)}, w {_dist(r['w_exact'] for r in ok)}")
        print(f"  ratio to it: v {_dist(r['v_rms'] / r['v_exact'] for r in ok)}, w {_dist(r['w_rms'] / r['w_exact'] for r in ok)}")
        print(f"  within 3 cm/s and 0.05 rad/s: {sum(1 for r in ok if r['v_rms'] < 0.03 and r['w_rms'] < 0.05)} "
              f"of {len(got)};  switch time {_dist(r['switched_at'] for r in ok)} s")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
