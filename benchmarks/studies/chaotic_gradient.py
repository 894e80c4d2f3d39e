"""Gradients of dam-break wall-pressure losses through the impact: how the exact gradient grows
with the horizon, the flow's finite-time Lyapunov exponent, and the windowed / ensemble
estimators against central finite differences of the ensemble-mean loss.

Parts (``--part``, run in the order given):

- ``horizon``: for each model, the exact gradient of a wall-pressure trace loss w.r.t. the
  model's coefficients (IP1 a0, a1; IP2 gamma, c; BP relax) after N steps (``--horizons``), its
  norm, whether every leaf is finite, and the windowed gradient (``--window``) at the longest
  horizon and at ``--long`` steps, with XLA's buffer estimate (MiB);
- ``lyapunov``: two forward runs whose fluid lattices differ by 1e-9 dx (rms); the rms particle
  separation d(t) and the slope of ln d over the growth phase (finite-time Lyapunov exponent, 1/s);
- ``validate``: for IP1 (a0, a1) and IP2 (gamma, c), each realisation's windowed gradient for
  every window of ``--windows`` (0 = exact) over ``--realisations`` time-step realisations, against
  central differences (+-``--fd-step`` relative) of the ensemble-mean loss over the same
  realisations: cosine similarity and sign agreement of the mean for subsets of 1, 2, 4, ... R
  realisations, relative bias and spread;
- ``twin``: a reference from one realisation at the true coefficients (time step x1.005, not one
  of the model's), a fit from 50 % off with the windowed estimator over the other realisations.

The loss: the wall-pressure probe against a reference, both averaged over 0.02 s, over 0-1 s
(the impact and the plateau), divided by (rho g H)^2, H = 0.8 m the column height.

    python benchmarks/studies/chaotic_gradient.py --part horizon lyapunov --set dx=0.02
    python benchmarks/studies/chaotic_gradient.py --part validate twin --set dx=0.04

Writes ``benchmarks/results/chaotic_gradient_<part>.json`` (``--out`` sets the folder).
"""
from __future__ import annotations

import argparse
import itertools
import os
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import jaxmps  # noqa: E402
from jaxmps import calibration as cal  # noqa: E402
from jaxmps.core.constants import G  # noqa: E402
from jaxmps.solver.scan import make_chunk  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, add_set, case_keys, commit, write_json  # noqa: E402

DEFAULTS = {"dx": 0.02}
FIT = {"ip1": ("a0", "a1"), "ip2": ("gamma", "c"), "bp": ("relax",)}
TRUTH = {"a0": 0.096, "a1": 0.96, "gamma": 0.01, "c": 1.001, "relax": 1.0}


def off(k: str, factor: float) -> float:
    """The true value of ``k`` moved by ``factor`` (for c, its excess over 1: c is 1 + O(1e-3))."""
    return 1.0 + factor * (TRUTH[k] - 1.0) if k == "c" else factor * TRUTH[k]
SMOOTH = 0.02  # s


def make(model, keys):
    return jaxmps.make_case("dam_break", **{**keys, "model": model})


def reference(case, n, dt_factor=1.005):
    """The wall-pressure trace of a realisation at another time step (the 'measurement')."""
    prm = case.params.replace(dt=case.dt * dt_factor)
    tr = jax.jit(lambda p: jaxmps.rollout(case, p, n))(prm)
    return cal.Trace(np.asarray(tr["time"]), np.asarray(tr["wall_pressure"]), "twin")


def loss_of(case, ref, smooth=SMOOTH):
    H = case.settings["column_height"]
    return cal.TraceLoss("wall_pressure", ref, window=smooth, t_max=float(ref.time[-1]),
                         scale=1000.0 * G * H)


def memory_mib(obj, values):
    f = jax.jit(jax.grad(lambda v, *inputs: obj.function(v, *inputs)[0]))
    m = f.lower(obj.coefficients(values), *obj.inputs).compile().memory_analysis()
    return (m.temp_size_in_bytes + m.argument_size_in_bytes) / 2**20 if m else float("nan")


def part_horizon(a, keys):
    rows = []
    for model in a.models:
        case = make(model, keys)
        fit = FIT[model]
        values = {k: off(k, 1.1) for k in fit}
        n_ref = max(a.horizons + [a.long])
        ref = reference(case, n_ref)
        runs = [(n, cal.Exact()) for n in a.horizons]
        runs += [(max(a.horizons), cal.Windowed(a.window, cal.Realisations(1)))]
        if model == a.models[0] and a.long:
            runs += [(a.long, cal.Windowed(a.window, cal.Realisations(1)))]
        for n, est in runs:
            obj = cal.Objective(case, loss_of(case, ref), fit, n, estimator=est)
            t = time.perf_counter()
            val, g, _ = obj(values)
            wall = time.perf_counter() - t
            row = {"model": model, "steps": n, "t_end_s": n * case.dt, "estimator": est.describe(),
                   "loss": val, "grad": g, "grad_norm": float(np.sqrt(sum(v * v for v in g.values()))),
                   "finite": bool(all(np.isfinite(v) for v in g.values())), "wall_s": wall,
                   "memory_MiB": memory_mib(obj, values)}
            rows.append(row)
            print(row, flush=True)
    return rows


def part_lyapunov(a, keys):
    rows = []
    for model in a.models:
        case = make(model, keys)
        n = max(a.horizons)
        states = cal.Realisations(2, perturb=1e-9).states(case.state, case.cfg.l0)
        chunk = 25
        step = make_chunk(case.cfg, case.probes, chunk)
        s = [jax.tree_util.tree_map(lambda x, i=i: x[i], states) for i in range(2)]
        t, d = [], []
        fluid = np.asarray(case.state.kind == jaxmps.Kind.FLUID)
        for _ in range(n // chunk):
            s = [step(si, case.params, chunk)[0] for si in s]
            both = np.asarray(s[0].active) & np.asarray(s[1].active) & fluid
            diff = np.asarray(s[0].position - s[1].position)[both]
            t.append(float(s[0].time))
            d.append(float(np.sqrt(np.mean(np.sum(diff**2, -1)))))
        t, d = np.array(t), np.array(d)
        grow = (d > 0) & (d < 1e-2 * case.cfg.l0)  # before saturation at the particle spacing
        lam = float(np.polyfit(t[grow], np.log(d[grow]), 1)[0]) if grow.sum() > 2 else float("nan")
        rows.append({"model": model, "time": t.tolist(), "separation_m": d.tolist(),
                     "ftle_per_s": lam, "fit_points": int(grow.sum())})
        print(model, "FTLE", lam, "1/s over", int(grow.sum()), "points", flush=True)
    return rows


def part_validate(a, keys):
    rows = []
    n = a.steps
    for model in ("ip1", "ip2"):
        case = make(model, keys)
        fit = FIT[model]
        ref = reference(case, n)
        loss = loss_of(case, ref)
        values = {k: off(k, 1.1) for k in fit}
        reals = cal.Realisations(a.realisations, spread=a.spread)
        fwd = cal.Objective(case, loss, fit, n, estimator=cal.Exact(reals))
        fd = {}
        for k in fit:
            h = a.fd_step * (values[k] - (1.0 if k == "c" else 0.0))
            lp = fwd.value({**values, k: values[k] + h})
            lm = fwd.value({**values, k: values[k] - h})
            fd[k] = (lp - lm) / (2 * h)
        fd_vec = np.array([fd[k] for k in fit])
        base = fwd.value(values)
        print(model, "FD of the ensemble mean", fd, "loss", base, flush=True)
        for w in a.windows:
            est = cal.Exact(reals) if w == 0 else cal.Windowed(w, reals)
            obj = cal.Objective(case, loss, fit, n, estimator=est)
            t = time.perf_counter()
            vals, g = obj.members(values)
            wall = time.perf_counter() - t
            G_ = np.stack([g[k] for k in fit], 1)  # (R, P)
            by_size = {}
            sizes = [s for s in (1, 2, 4, 8, 16) if s <= len(vals)]
            for size in sizes:
                cos, sign = [], []
                for sub in itertools.islice(itertools.combinations(range(len(vals)), size), 70):
                    m = G_[list(sub)].mean(0)
                    cos.append(float(m @ fd_vec / (np.linalg.norm(m) * np.linalg.norm(fd_vec) + 1e-300)))
                    sign.append(bool(np.all(np.sign(m) == np.sign(fd_vec))))
                by_size[size] = {"cosine_mean": float(np.mean(cos)), "cosine_min": float(np.min(cos)),
                                 "sign_fraction": float(np.mean(sign))}
            mean = G_.mean(0)
            row = {"model": model, "window_steps": w, "fit": list(fit), "values": values,
                   "fd": fd, "fd_step_rel": a.fd_step, "loss_mean": base,
                   "member_losses": vals.tolist(), "member_grads": G_.tolist(),
                   "mean_grad": mean.tolist(), "cosine": float(mean @ fd_vec / (np.linalg.norm(mean) * np.linalg.norm(fd_vec) + 1e-300)),
                   "rel_bias": (np.abs(mean - fd_vec) / np.abs(fd_vec)).tolist(),
                   "rel_spread": (G_.std(0) / np.abs(fd_vec)).tolist(), "by_size": by_size,
                   "wall_s": wall}
            rows.append(row)
            print(model, "W", w, "cos", row["cosine"], by_size, flush=True)
    return rows


def part_differences(a, keys):
    """The difference estimator on realisations other than the finite-difference reference's
    (time steps over +-1.5 % instead of +-1 %), for several steps h and ensemble sizes."""
    rows = []
    n = a.steps
    for model in a.twin_models:
        case = make(model, keys)
        fit = FIT[model]
        loss = loss_of(case, reference(case, n))
        values = {k: off(k, 1.1) for k in fit}
        fwd = cal.Objective(case, loss, fit, n, estimator=cal.Exact(cal.Realisations(a.realisations, spread=a.spread)))
        fd = {}
        for k in fit:
            h = a.fd_step * (values[k] - (1.0 if k == "c" else 0.0))
            fd[k] = (fwd.value({**values, k: values[k] + h}) - fwd.value({**values, k: values[k] - h})) / (2 * h)
        fd_vec = np.array([fd[k] for k in fit])
        print(model, "FD of the ensemble mean", fd, flush=True)
        for h, r in a.diff_settings:
            est = cal.Differences(h, cal.Realisations(r, spread=1.5 * a.spread))
            t = time.perf_counter()
            val, g, members = cal.Objective(case, loss, fit, n, estimator=est)(values)
            est_vec = np.array([g[k] for k in fit])
            cos = float(est_vec @ fd_vec / (np.linalg.norm(est_vec) * np.linalg.norm(fd_vec)))
            row = {"model": model, "step": h, "realisations": r, "fd": fd, "estimate": g,
                   "cosine": cos, "sign_match": bool(np.all(np.sign(est_vec) == np.sign(fd_vec))),
                   "rel_error": (np.abs(est_vec - fd_vec) / np.abs(fd_vec)).tolist(),
                   "loss": val, "member_losses": members.tolist(), "wall_s": time.perf_counter() - t}
            rows.append(row)
            print(model, "h", h, "R", r, "cos", cos, g, flush=True)
    return rows


def part_twin(a, keys):
    rows = []
    n = a.steps
    for model in a.twin_models:
        case = make(model, keys)
        fit = FIT[model]
        ref = reference(case, n)
        start = {k: off(k, 1.5) for k in fit}
        start.update({k: float(v) for k, v in (x.split("=") for x in a.start)})  # a continuation
        reals = cal.Realisations(a.twin_realisations, spread=a.spread, combine=a.combine)
        est = (cal.Differences(a.diff_step, reals) if a.twin_estimator == "differences"
               else cal.Windowed(a.window, reals))
        import optax

        H = case.settings["column_height"]
        terms = [loss_of(case, ref, a.smooth) if f == "trace" else
                 cal.TraceLoss("wall_pressure", ref, window=a.rough_window, t_max=float(ref.time[-1]),
                               scale=1000.0 * G * H, feature=cal.Feature(f)) for f in a.features]
        res = cal.calibrate(case, terms, fit, n, estimator=est, start=start,
                            iterations=a.iterations, optimizer=optax.adam(a.lr), progress=False)
        err = {k: res.best[k] / TRUTH[k] - 1 if k != "c" else (res.best[k] - 1) / (TRUTH[k] - 1) - 1
               for k in fit}
        row = {"model": model, "smooth_s": a.smooth, "lr": a.lr, "combine": a.combine, "features": a.features, "truth": {k: TRUTH[k] for k in fit}, "start": start,
               "best": res.best, "rel_error": err, "loss_initial": res.loss_initial,
               "loss_best": res.loss_best, "history": res.history, "wall_s": res.wall_s,
               "settings": res.settings}
        rows.append(row)
        print(model, "twin", res.best, err, flush=True)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", nargs="+", default=["horizon", "lyapunov"],
                    choices=("horizon", "lyapunov", "validate", "differences", "twin"))
    add_set(ap, DEFAULTS, "dam_break keys")
    ap.add_argument("--models", nargs="+", default=["ip1", "ip2", "bp"])
    ap.add_argument("--horizons", type=int, nargs="+", default=[100, 300, 1000])
    ap.add_argument("--long", type=int, default=5000, help="windowed gradient at this many steps (0: none)")
    ap.add_argument("--window", type=int, default=50, help="steps per window (horizon, twin)")
    ap.add_argument("--windows", type=int, nargs="+", default=[10, 50, 200, 0], help="validate: 0 = exact")
    ap.add_argument("--steps", type=int, default=1000, help="validate/twin rollout length")
    ap.add_argument("--realisations", type=int, default=8)
    ap.add_argument("--spread", type=float, default=0.02)
    ap.add_argument("--fd-step", type=float, default=0.1)
    ap.add_argument("--twin-models", nargs="+", default=["ip1", "ip2"])
    ap.add_argument("--twin-realisations", type=int, default=4)
    ap.add_argument("--iterations", type=int, default=15)
    ap.add_argument("--smooth", type=float, default=SMOOTH, help="twin: the loss's moving average, s")
    ap.add_argument("--lr", type=float, default=0.05, help="twin: Adam's learning rate (logits)")
    ap.add_argument("--start", nargs="*", default=[], metavar="NAME=VALUE",
                    help="twin: start values instead of 50 %% off (to continue a fit)")
    ap.add_argument("--features", nargs="+", default=["trace"],
                    help="twin: the loss terms (trace = the smoothed trace; a Feature name otherwise)")
    ap.add_argument("--rough-window", type=float, default=0.05, help="twin: features' moving average, s")
    ap.add_argument("--combine", choices=[c.value for c in cal.Combine], default="mean_loss",
                    help="twin: how the loss combines the realisations")
    ap.add_argument("--twin-estimator", choices=("differences", "windowed"), default="differences")
    ap.add_argument("--diff-step", type=float, default=0.1, help="twin: the difference step (logits)")
    ap.add_argument("--diff-settings", nargs="+", default=["0.1:4", "0.2:4", "0.1:8"],
                    help="differences: STEP:REALISATIONS pairs")
    ap.add_argument("--out", default=RESULTS)
    a = ap.parse_args(argv)
    keys = case_keys(a, DEFAULTS)
    a.diff_settings = [(float(x.split(":")[0]), int(x.split(":")[1])) for x in a.diff_settings]
    parts = {"horizon": part_horizon, "lyapunov": part_lyapunov, "validate": part_validate,
             "differences": part_differences, "twin": part_twin}
    for p in a.part:
        t = time.perf_counter()
        rows = parts[p](a, keys)
        write_json(os.path.join(a.out, f"chaotic_gradient_{p}.json"),
                   {"part": p, "keys": keys, "commit": commit(), "wall_s": time.perf_counter() - t,
                    "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
