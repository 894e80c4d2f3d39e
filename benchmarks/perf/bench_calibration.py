"""Cost and memory of one calibration iteration: the dam break's wall pressure, IP1 (a0, a1), each
estimator (the default central differences over 4 realisations, windowed sensitivities over 4,
the exact gradient of one realisation), at several resolutions.

Measures, for each dx in a fresh subprocess (so peak RSS is that run's own): the forward ensemble
(the loss of every realisation, s), one optimiser iteration (value and estimated gradient and the
update, s), their ratio, compile times (s), XLA's buffer estimate of the iteration (MiB) and peak
RSS (MiB). No external reference: the forward ensemble is the baseline.

    python benchmarks/perf/bench_calibration.py --dx 0.02 0.01 --steps 200
    python benchmarks/perf/bench_calibration.py --dx 0.02 --steps 1000 --estimators differences exact

Runtime on the 2-core CPU: about 6 min for ``--dx 0.02 0.01 --steps 200`` (the default), most of
it dx 0.01 and compilation. Writes
``benchmarks/results/calibration_cost.json`` (one row per dx and estimator).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, write_json  # noqa: E402

CHILD = r"""
import json, resource, sys, time
import jax
jax.config.update("jax_enable_x64", True)
import numpy as np
import jaxmps
from jaxmps import calibration as cal
dx, n, R, W, kind = float(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
case = jaxmps.make_case("dam_break", dx=dx, model="ip1")
tr = jax.jit(lambda p: jaxmps.rollout(case, p, n))(case.params.replace(dt=case.dt * 1.005))
ref = cal.Trace(np.asarray(tr["time"]), np.asarray(tr["wall_pressure"]))
loss = cal.TraceLoss("wall_pressure", ref, window=0.02, scale=1000 * 9.81 * 0.8)
est = {"exact": lambda: cal.Exact(), "windowed": lambda: cal.Windowed(W, cal.Realisations(R)),
       "differences": lambda: cal.Differences(0.1, cal.Realisations(R))}[kind]()
obj = cal.Objective(case, loss, ("a0", "a1"), n, estimator=est)
v = obj.coefficients({"a0": 0.11, "a1": 0.9})
fwd = jax.jit(lambda v, *i: obj.function(v, *i)[0])
grad = jax.jit(est.value_and_grad(cal.objective.compiled_loss(obj.parts.key)))  # the estimator's
out = {"dx": dx, "steps": n, "particles": case.n_particles, "estimator": est.describe(),
       "device": str(jax.devices()[0]), "jax": jax.__version__}
for name, f in (("forward", fwd), ("iteration", grad)):
    t = time.perf_counter()
    comp = f.lower(v, *obj.inputs).compile()
    out[name + "_compile_s"] = time.perf_counter() - t
    m = comp.memory_analysis()
    out[name + "_xla_MiB"] = ((m.temp_size_in_bytes + m.argument_size_in_bytes) if m else 0) / 2**20
    jax.block_until_ready(comp(v, *obj.inputs))
    t = time.perf_counter()
    r = jax.block_until_ready(comp(v, *obj.inputs))
    out[name + "_s"] = time.perf_counter() - t
out["ratio"] = out["iteration_s"] / out["forward_s"]
out["finite"] = bool(all(np.isfinite(float(x)) for x in r[1].values()))  # r = ((loss, aux), grad)
out["peak_rss_MiB"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps(out))
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dx", type=float, nargs="+", default=[0.02, 0.01])
    ap.add_argument("--steps", type=int, default=200, help="rollout length")
    ap.add_argument("--realisations", type=int, default=4)
    ap.add_argument("--window-steps", type=int, default=50)
    ap.add_argument("--estimators", nargs="+", default=["differences", "windowed", "exact"],
                    choices=("differences", "windowed", "exact"))
    ap.add_argument("--out", default=os.path.join(RESULTS, "calibration_cost.json"), help="JSON path")
    a = ap.parse_args(argv)
    rows = []
    for dx in a.dx:
        for kind in a.estimators:
            r = subprocess.run([sys.executable, "-c", CHILD, str(dx), str(a.steps), str(a.realisations),
                                str(a.window_steps), kind], capture_output=True, text=True)
            if r.returncode:
                sys.stderr.write(r.stderr[-2000:])
                return 1
            x = json.loads(r.stdout.strip().splitlines()[-1])
            rows.append(x)
            print(f"dx {dx:g} {x['estimator']['estimator']:8s} R={x['estimator']['realisations']['n']} "
                  f"{a.steps} steps, {x['particles']} particles: forward {x['forward_s']:.2f} s, "
                  f"iteration {x['iteration_s']:.2f} s ({x['ratio']:.2f}x), compile "
                  f"{x['forward_compile_s']:.0f}/{x['iteration_compile_s']:.0f} s, XLA "
                  f"{x['iteration_xla_MiB']:.0f} MiB, peak RSS {x['peak_rss_MiB']:.0f} MiB", flush=True)
    write_json(a.out, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
