"""Fit IP1 (a0, a1) or IP2 (gamma, c) to the Lobovsky et al. (2014) H = 300 mm wall-pressure sensors
1, 3, 4 by gradient through the whole rollout, then check whether the fitted coefficients also improve
the Buchner (2002) sensor P1 (a transfer check).

Measures: the loss before and after the fit, the fitted coefficients, and the rms error of the 0.02 s
moving average of p* = p/(rho g H) against each measured trace over t* = t sqrt(g/H) in [2, t*_end]
(Lobovsky sensors before / after; Buchner P1 with the start and the fitted coefficients). 2D runs of
a 3D experiment: the data (``lobovsky_2014_h300_p*.csv``, ``buchner_2002_pressure_p1_trixi.csv``)
are the reference.

    python benchmarks/validation/calibrate_lobovsky.py --set model=ip1 dx=0.02 --iterations 6
    python benchmarks/validation/calibrate_lobovsky.py --set model=ip2

Runtime on the 2-core CPU: about 10 min for the default six iterations at dx 0.02 (estimate: each
iteration a forward and a reverse pass through the whole rollout). ``--set`` takes ``dam_break`` keys
for both experiments (defaults model=ip1 dx=0.02; model ip1 or ip2).

Writes ``benchmarks/results/calibration/<model>/calibration.json``, ``loss.png``, ``trace.png`` and
``transfer.json`` (the summary) there (``--out`` sets the folder).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import jaxmps  # noqa: E402
import jaxmps.data  # noqa: E402
from jaxmps import calibration as cal  # noqa: E402
from jaxmps.analysis import signals  # noqa: E402
from jaxmps.core.constants import G  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, add_set, case_keys, write_json  # noqa: E402

SENSORS = [("wall_pressure_1", "lobovsky_2014_h300_p1.csv"),
           ("wall_pressure_3", "lobovsky_2014_h300_p3.csv"),
           ("wall_pressure_4", "lobovsky_2014_h300_p4.csv")]
FIT = {"ip1": ("a0", "a1"), "ip2": ("gamma", "c")}
RHO = 1000.0
DEFAULTS = {"model": "ip1", "dx": 0.02}


def rms_star(t, p, ref, H, t_star_lo, t_star_hi, window):
    ts = math.sqrt(H / G)
    ps = signals.moving_average(t, p, window) / (RHO * G * H)
    tt = ref.time / ts
    sel = (tt >= t_star_lo) & (tt <= t_star_hi)
    return float(np.sqrt(np.mean((np.interp(ref.time[sel], t, ps)
                                  - ref.value[sel] / (RHO * G * H)) ** 2)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_set(ap, DEFAULTS, "dam_break keys of both experiments")
    ap.add_argument("--t-star", type=float, default=5.5, help="end of the fit window, t* = t sqrt(g/H)")
    ap.add_argument("--window", type=float, default=0.02, help="moving average, s")
    ap.add_argument("--iterations", type=int, default=6, help="optimiser iterations")
    ap.add_argument("--out", default=os.path.join(RESULTS, "calibration"), help="results folder")
    a = ap.parse_args(argv)
    keys = case_keys(a, DEFAULTS)
    model = keys["model"]
    if model not in FIT:
        ap.error(f"model={model}: fits {', '.join(FIT)}")
    out = os.path.join(a.out, model)
    case = jaxmps.make_case("dam_break", preset="lobovsky_h300", **keys)
    H = case.settings["column_height"]
    ts = math.sqrt(H / G)
    n = int(round(a.t_star * ts / case.dt))
    refs = [cal.load_reference(jaxmps.data.path(f), H=H) for _, f in SENSORS]
    losses = [cal.TraceLoss(p, r, window=a.window, t_min=2.0 * ts, t_max=a.t_star * ts,
                            scale=RHO * G * H) for (p, _), r in zip(SENSORS, refs)]
    res = cal.calibrate(case, losses, FIT[model], n, iterations=a.iterations)
    cal.report(res, out, scale=RHO * G * H, time_scale=ts)
    before, after = {}, {}
    for (p, _), r in zip(SENSORS, refs):
        before[p] = rms_star(res.times, res.trace_initial[p], r, H, 2.0, a.t_star, a.window)
        after[p] = rms_star(res.times, res.trace_best[p], r, H, 2.0, a.t_star, a.window)
    # transfer: Buchner P1 with the start and the fitted coefficients
    bu = jaxmps.make_case("dam_break", preset="buchner_2002", **keys)
    Hb = bu.settings["column_height"]
    tb = math.sqrt(Hb / G)
    refb = cal.load_reference(jaxmps.data.path("buchner_2002_pressure_p1_trixi.csv"), H=Hb)
    nb = int(round(min(a.t_star + 1.0, refb.time[-1] / tb) * tb / bu.dt))
    transfer = {}
    run_bu = jax.jit(lambda q: jaxmps.rollout(bu, q, nb, chunk=50))
    for label, prm in (("start", bu.params), ("fitted", bu.params.replace(**res.best))):
        tr = run_bu(prm)
        if int(tr["status"][-1]):
            transfer[label] = float("nan")  # the run failed: no comparison
            continue
        transfer[label] = rms_star(np.asarray(tr["time"]), np.asarray(tr["wall_pressure_1"]),
                                   refb, Hb, 2.0, nb * bu.dt / tb, a.window * tb / ts)
    summary = {"model": model, "dx": keys["dx"], "steps": n, "fit": FIT[model],
               "start": res.initial, "fitted": res.best,
               "loss": [res.loss_initial, res.loss_best],
               "lobovsky_rms_p_star_before": before, "lobovsky_rms_p_star_after": after,
               "buchner_p1_rms_p_star": transfer, "wall_s": res.wall_s,
               "iterations": len(res.history)}
    print(json.dumps(summary, indent=1))
    write_json(os.path.join(out, "transfer.json"), summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
