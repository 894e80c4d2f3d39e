"""Linear stability of still water on the lattice: the step's leading eigenvalue and mode.

The ``standing_wave`` tank at rest (``a = 0``; 0.4 m wide, h = 0.2 m, dx 0.01, dt 1e-3 s, float64, CG
to 1e-12), first settled for ``--settle`` s with every fluid velocity damped at ``--gamma`` /s
(:func:`jaxmps.analysis.stability.settle`: the lattice's nearest fixed point), then the leading
eigenvalue of the step's Jacobian by ``--iters`` power iterations of ``jax.jvp``
(:func:`jaxmps.analysis.stability.leading_mode`). A positive rate is growth from round-off at rest,
the still water's noise before it saturates (``validation/still_water.py``). Measures, per variant:
the rate (1/s) and its ratio to sqrt(g/l0), the rows-sliding rate a pencil model of the gradient's
one-body repulsion predicts (:func:`jaxmps.analysis.stability.rows_sliding_estimate`, the reference
the rate is read against; 0 where it finds the lattice stable against that mode, nan off the square
lattice), the settled state's fixed-point residual (m), where the mode lives (surface rows, wall
columns), its horizontal share and the lattice correlations of its horizontal displacement (+1 along
x and -1 along z: rows sliding against each other; -1 / -1: a checkerboard).

    python benchmarks/studies/lattice_stability.py
    python benchmarks/studies/lattice_stability.py --tag rg25_rh --variants ip1:grad_correction=1,p_art=10,re_grad=2.5 \
        ip1:grad_correction=1,p_art=10,re_grad=2.5,re_hat=1.55
    python benchmarks/studies/lattice_stability.py --set dx=0.02 --variants ip1:grad_correction=1,p_art=0,lattice=hex

Each variant is ``model[:key=value,...]`` (case keys) over the ``--set`` keys of every variant
(defaults dx=0.01 dt=1e-3 cg_tol=1e-12 cg_maxiter=2000).

Runtime on the 2-core CPU: 40-70 s a variant on one core (measured 2026-12-17), about 8 min for the
default eight.

Writes ``benchmarks/results/lattice_stability_<tag>.json`` and a figure of each mode to
``benchmarks/results/figures/``.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import jaxmps  # noqa: E402
from jaxmps.analysis import stability  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, add_set, case_keys, commit, parse_variant, write_json  # noqa: E402

DEFAULT = ["ip1:grad_correction=1,p_art=0", "ip1:grad_correction=1,p_art=10",
           "ip1:grad_correction=1,p_art=0,p_hat_weight=0.5", "ip1:grad_correction=1,p_art=0,p_hat_weight=0",
           "ip1:grad_correction=1,p_art=0,gz=-2.4525", "ip1", "ip2:grad_correction=1", "bp"]


DEFAULTS = {"dx": 0.01, "dt": 1e-3, "cg_tol": 1e-12, "cg_maxiter": 2000}


def one(spec: str, base: dict, gamma: float, t_settle: float, n_iter: int) -> dict:
    model, kw = parse_variant(spec)
    keys = {**base, "a": 0.0, **kw}
    case = jaxmps.make_case("standing_wave", model=model, **keys)
    dx = float(keys["dx"])
    t0 = time.perf_counter()
    s = stability.settle(case, gamma, t_settle)
    mode = stability.leading_mode(case, s, n_iter)
    shape = stability.mode_shape(mode, case.cfg.l0)
    g = float(np.hypot(float(case.params.gx), float(case.params.gz)))
    # the one-body term's own radius (re_hat) where it has one: that kernel is what buckles
    est = (stability.rows_sliding_estimate(case.cfg.hat_kernel or case.cfg.re_grad, case.cfg.l0, g,
                                           float(case.params.p_hat_weight))["rate"]
           if case.cfg.lattice == "square" else float("nan"))
    return {"variant": spec, "dx": dx, "dt": float(case.params.dt), "rate_per_s": mode["rate"],
            "rate_over_sqrt_g_l0": mode["rate"] / np.sqrt(g / case.cfg.l0) if g > 0 else float("nan"),
            "rate_spread_last_100": float(np.std(mode["rates"][-100:])),
            "rows_sliding_estimate_per_s": est,
            "fixed_point_residual_m": mode["fixed_point_residual"], **shape,
            "wall_s": time.perf_counter() - t0, "n_particles": case.n_particles,
            "mode": {"x": mode["position"].tolist(), "dx": mode["dx"].tolist()}}


def figure(r: dict, tag: str) -> str:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x, dx = np.asarray(r["mode"]["x"]), np.asarray(r["mode"]["dx"])
    fig, ax = plt.subplots(1, 2, figsize=(11, 3.4))
    for a, c, name in ((ax[0], dx[:, 0], "horizontal"), (ax[1], dx[:, 1], "vertical")):
        m = np.abs(c).max() or 1.0
        sc = a.scatter(x[:, 0], x[:, 1], c=c, s=10, cmap="RdBu", vmin=-m, vmax=m)
        a.set_aspect("equal")
        a.set_title(f"{name} displacement of the mode")
        a.set_xlabel("x (m)")
        fig.colorbar(sc, ax=a, shrink=0.8)
    ax[0].set_ylabel("z (m)")
    fig.suptitle(f"{r['variant']}, dx {r['dx']:g}: growth {r['rate_per_s']:.1f} /s", fontsize=9)
    out = os.path.join(RESULTS, "figures")
    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, f"lattice_mode_{tag}_{r['variant'].replace(':', '_').replace(',', '_').replace('=', '')}.png")
    fig.savefig(path, dpi=90, bbox_inches="tight")
    plt.close(fig)
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", nargs="+", default=DEFAULT, metavar="MODEL[:KEY=VALUE,...]",
                    help="the settings compared")
    add_set(ap, DEFAULTS, "standing_wave keys of every variant")
    ap.add_argument("--gamma", type=float, default=1000.0, help="velocity damping of the settling, 1/s")
    ap.add_argument("--settle", type=float, default=1.0, help="settling time, s")
    ap.add_argument("--iters", type=int, default=1000, help="power iterations")
    ap.add_argument("--tag", default="default", help="results file tag")
    args = ap.parse_args(argv)
    base = case_keys(args, DEFAULTS)
    rows = []
    print("| variant | rate (1/s) | pencil estimate (1/s) | rate / sqrt(g/l0) | fixed-point residual (m) "
          "| surface rows | wall columns | horizontal | corr x / z |\n|---|---|---|---|---|---|---|---|---|",
          flush=True)
    for spec in args.variants:
        r = one(spec, base, args.gamma, args.settle, args.iters)
        r["figure"] = figure(r, args.tag)
        rows.append(r)
        print(f"| {spec} | {r['rate_per_s']:.1f} | {r['rows_sliding_estimate_per_s']:.1f} | "
              f"{r['rate_over_sqrt_g_l0']:.2f} | "
              f"{r['fixed_point_residual_m']:.1e} | {r['surface_rows']:.3f} | {r['wall_columns']:.3f} | "
              f"{r['horizontal']:.2f} | {r['corr_x']:+.2f} / {r['corr_z']:+.2f} |", flush=True)
    write_json(os.path.join(RESULTS, f"lattice_stability_{args.tag}.json"), {
        "benchmark": "lattice_stability", "commit": commit(), "jax": jax.__version__,
        "device": str(jax.devices()[0]), "platform": platform.platform(), "dtype": "float64",
        "dx": base["dx"], "dt": base["dt"], "gamma": args.gamma, "settle": args.settle, "iters": args.iters,
        "runs": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
