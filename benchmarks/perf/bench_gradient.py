"""Forward vs reverse-mode cost of a rollout gradient: the dam break at dx = 0.02, IP1.

Measures, for each rollout length in a fresh subprocess (so peak RSS is that length's own): the
time of the jitted rollout (forward, s) and of ``jit(grad)`` of a loss (mean wall pressure^2 /1e8 +
mean front) w.r.t. the model's coefficients (IP1: a0, a1, a2; IP2: gamma, c; BP: relax, nu)
through ``rollout(chunk=--chunk)`` (s), their ratio, compile times (s), XLA's buffer estimate
(``memory_analysis``, MiB) and peak RSS (MiB). No external reference: the forward run is the baseline.

    python benchmarks/perf/bench_gradient.py --steps 100 1000 --memory-only 5000
    python benchmarks/perf/bench_gradient.py --steps 100 --set model=ip2 dx=0.02

Runtime on the 2-core CPU: about 6 min for ``--steps 100 1000`` (measured 2026-12-14: forward 2.9 /
29 s, gradient 12 / 96 s, compiles 6-16 s; each timed call runs twice), plus about 20 s of compile
per ``--memory-only`` length. ``--set`` takes any ``dam_break`` key (defaults model=ip1 dx=0.02).

Writes ``benchmarks/results/gradient.json`` (a list, one row per length).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, add_set, case_keys, write_json  # noqa: E402

DEFAULTS = {"model": "ip1", "dx": 0.02}

CHILD = r"""
import json, resource, sys, time
import jax, jax.numpy as jnp
jax.config.update("jax_enable_x64", True)
import jaxmps
n, chunk, keys, run = int(sys.argv[1]), int(sys.argv[2]), json.loads(sys.argv[3]), sys.argv[4] == "run"
case = jaxmps.make_case("dam_break", **keys)
model, dx = keys["model"], keys["dx"]
fit = ("a0", "a1", "a2") if model == "ip1" else ("gamma", "c") if model == "ip2" else ("relax", "nu")

def loss(z):
    tr = jaxmps.rollout(case, case.params.replace(**z), n, chunk=chunk)
    return jnp.mean(tr["wall_pressure"] ** 2) / 1e8 + jnp.mean(tr["front"])

z0 = {k: getattr(case.params, k) for k in fit}
fwd = jax.jit(loss)
grad = jax.jit(jax.grad(loss))
out = {"steps": n, "chunk": chunk, "model": model, "dx": dx,
       "particles": case.n_particles, "device": str(jax.devices()[0]),
       "jax": jax.__version__}
for name, f in (("forward", fwd), ("gradient", grad)):
    t = time.perf_counter()
    lowered = f.lower(z0)
    comp = lowered.compile()
    out[name + "_compile_s"] = time.perf_counter() - t
    m = comp.memory_analysis()
    out[name + "_xla_temp_MiB"] = (m.temp_size_in_bytes if m else 0) / 2**20
    if not run:  # memory estimate only (long rollouts: XLA's buffer plan, no execution)
        continue
    jax.block_until_ready(comp(z0))
    t = time.perf_counter()
    r = jax.block_until_ready(comp(z0))
    out[name + "_s"] = time.perf_counter() - t
if run:
    out["ratio"] = out["gradient_s"] / out["forward_s"]
out["peak_rss_MiB"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps(out))
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, nargs="+", default=[100, 1000], help="rollout lengths, timed")
    ap.add_argument("--chunk", type=int, default=16, help="steps per checkpointed chunk")
    add_set(ap, DEFAULTS, "dam_break keys")
    ap.add_argument("--memory-only", type=int, nargs="*", default=[], metavar="STEPS",
                    help="lengths for which only XLA's buffer estimate is taken (no execution)")
    ap.add_argument("--out", default=os.path.join(RESULTS, "gradient.json"), help="JSON path")
    a = ap.parse_args(argv)
    keys = json.dumps(case_keys(a, DEFAULTS))
    rows = []
    for n, mode in [(n, "run") for n in a.steps] + [(n, "memory") for n in a.memory_only]:
        r = subprocess.run([sys.executable, "-c", CHILD, str(n), str(a.chunk), keys, mode],
                           capture_output=True, text=True)
        if r.returncode:
            sys.stderr.write(r.stderr[-2000:])
            return 1
        rows.append(json.loads(r.stdout.strip().splitlines()[-1]))
        x = rows[-1]
        timing = (f"forward {x['forward_s']:8.2f} s  gradient {x['gradient_s']:8.2f} s "
                  f"({x['ratio']:.2f}x)" if mode == "run" else "(memory estimate only)")
        print(f"{n:6d} steps  {timing}  compile {x['forward_compile_s']:.1f}/"
              f"{x['gradient_compile_s']:.1f} s  XLA temp forward {x['forward_xla_temp_MiB']:.0f} / "
              f"gradient {x['gradient_xla_temp_MiB']:.0f} MiB  peak RSS {x['peak_rss_MiB']:.0f} MiB",
              flush=True)
    write_json(a.out, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
