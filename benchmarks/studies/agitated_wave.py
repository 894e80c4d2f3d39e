"""The large solitary wave sent into agitated water: does the water's agitation set its decay?

At dt 1e-3 the 0.07 m wave of the 6 m flume loses 3-5 % of H per metre at every setting tried with
the goring paddle, and only the short step (dt 5e-4 with the paper's a0, a1), whose still water is
2-3 times louder, removed that loss. This script separates the agitation from the step. Every
``--every`` steps it adds a Gaussian velocity kick of ``KICK`` m/s per component to every fluid
particle (``--kicks``, one run each): a crude heat bath (the next pressure solve removes the
compressive part of the kick, the scheme's own damping balances the rest). The kicks come from a
seeded NumPy generator on the host between jitted chunks (``jaxmps.analysis.stability.damped_chunk``
without damping), so runs are reproducible. Measures:

- the bulk's rms speed ahead of the wave (4.6 < x < 5.8 m, z < h - 3 dx), m/s, at 1, 2 and 3 s;
- the volume gauge at 1, 1.5, ..., 4 m after every chunk: the case's own ``volume_<i>`` probes
  (:class:`jaxmps.cases.probes.VolumeGauge`, sigma = 1.5 dx) evaluated on the state;
- its crest error against H (:func:`jaxmps.analysis.waves.profile_metrics`, fraction of H) and the
  least-squares slope along the flume (fraction of H per m); the ideal-fluid reference loses 0.3 % a metre.

    python benchmarks/studies/agitated_wave.py --kicks 0 0.015 0.025
    python benchmarks/studies/agitated_wave.py --set H=0.02 --kicks 0 0.015 --tag h02

``--kicks 0`` reproduces ``validation/solitary_wave.py``'s seven volume crests, to within the 10 ms
sampling. ``--set`` takes ``solitary_wave`` keys over the study's (model=ip1 H=0.07 dx=0.01
flume_length=6.0 and the corrected gradient, P_a = 10 Pa and the goring paddle the study was made
with: grad_correction=1 p_art=10 paddle_law=goring).

Runtime on the 2-core CPU: about 4 min a run on one core, about 12 min for the default three kicks.

Writes ``benchmarks/results/agitated_wave_<tag>.json``.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxmps  # noqa: E402
from jaxmps.analysis import stability  # noqa: E402
from jaxmps.analysis import waves as fl  # noqa: E402
from jaxmps.core.state import Kind, status_message  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, add_set, case_keys, commit, write_json  # noqa: E402

GAUGES = np.arange(1.0, 4.01, 0.5)  # m
DEFAULTS = {"model": "ip1", "H": 0.07, "dx": 0.01, "flume_length": 6.0,
            "grad_correction": 1.0, "p_art": 10.0, "paddle_law": "goring"}


def run_one(kick: float, seed: int, every: int, keys: dict) -> dict:
    """One wave (``keys``: the solitary_wave keys): the crest error (fraction of H) at each gauge,
    its slope (per m) and the agitation ahead of the wave (m/s)."""
    case = jaxmps.make_case("solitary_wave", **{**keys, "gauges": tuple(GAUGES)})
    H, dx = float(keys["H"]), float(keys["dx"])
    # recorded as before: H and dx apart, the study's fixed model and flume only where changed
    keys = {k: v for k, v in keys.items() if k not in ("H", "dx")
            and not (k in ("model", "flume_length") and v == DEFAULTS[k])}
    l0, h = case.cfg.l0, case.settings["depth_built"]
    theory = case.settings["wave_theory"]
    s, prm = case.state, case.params
    fluid = np.asarray(s.kind) == Kind.FLUID
    fluid_rows = jnp.asarray(fluid)[:, None]
    chunk = stability.damped_chunk(case.cfg, every)
    probes = {p.name: p for p in case.probes}
    gauges = [probes[f"volume_{i}"] for i in range(1, len(GAUGES) + 1)]  # in the order of GAUGES
    read = jax.jit(lambda st: jnp.stack([g(st, case.cfg) for g in gauges]))
    t_end = fl.crest_time(GAUGES[-1], H, h, theory=theory) + 0.3
    rng = np.random.default_rng(seed)
    t, eta, agitation = [], [], []
    t0 = time.perf_counter()
    for _ in range(int(round(t_end / (every * float(prm.dt))))):
        s = chunk(s, prm, 1.0, fluid_rows)
        if kick > 0:
            du = rng.normal(0.0, kick, size=(s.capacity, 2)) * fluid[:, None]
            s = s.replace(velocity=s.velocity + jnp.asarray(du, dtype=s.velocity.dtype))
        p, u = np.asarray(s.position), np.asarray(s.velocity)
        t.append(float(s.time))
        eta.append(np.asarray(read(s)))
        ahead = fluid & (p[:, 0] > 4.6) & (p[:, 0] < 5.8) & (p[:, 1] < h - 3 * l0)
        agitation.append(float(np.sqrt(np.mean(np.sum(u[ahead] ** 2, axis=1)))))
    if int(s.status):
        raise SystemExit(f"H={H} kick={kick}: the run set status bits "
                         f"{status_message(int(s.status))}")
    t, eta, agitation = np.array(t), np.array(eta), np.array(agitation)
    crest = [float(fl.profile_metrics(t, eta[:, i], H, h, theory=theory)["crest_error"])
             for i in range(len(GAUGES))]
    return {"H": H, "kick": kick, "seed": seed, "every": every, "dx": dx, "keys": keys,
            "crest_error": crest, "crest_per_m": float(np.polyfit(GAUGES, crest, 1)[0]),
            "agitation": {str(tt): float(agitation[np.argmin(np.abs(t - tt))]) for tt in (1.0, 2.0, 3.0)},
            "wall_s": time.perf_counter() - t0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_set(ap, DEFAULTS, "solitary_wave keys")
    ap.add_argument("--kicks", type=float, nargs="+", default=[0.0, 0.015, 0.025],
                    help="kick rms per component, m/s, one run each")
    ap.add_argument("--seed", type=int, default=1, help="seed of the kicks")
    ap.add_argument("--every", type=int, default=10, help="steps between kicks (and gauge samples)")
    ap.add_argument("--tag", default="default", help="results file tag")
    a = ap.parse_args(argv)
    keys = case_keys(a, DEFAULTS)
    rows = [run_one(k, a.seed, a.every, keys) for k in a.kicks]
    print(f"| kick (mm/s per {a.every} steps) | bulk ahead at 1 / 2 / 3 s (mm/s) | volume crest at "
          + ", ".join(f"{x:g}" for x in GAUGES) + " m (%) | slope (% of H per m) |")
    print("|---|---|---|---|")
    for r in rows:
        ag = " / ".join(f"{1e3 * v:.1f}" for v in r["agitation"].values())
        cr = " ".join(f"{100 * c:+.1f}" for c in r["crest_error"])
        print(f"| {1e3 * r['kick']:.0f} | {ag} | {cr} | {100 * r['crest_per_m']:+.2f} |")
    out = os.path.join(RESULTS, f"agitated_wave_{a.tag}.json")
    write_json(out, {"commit": commit(), "host": platform.node(), "jax": jax.__version__,
                     "argv": sys.argv[1:], "runs": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
