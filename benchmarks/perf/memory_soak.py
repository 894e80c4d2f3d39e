"""Memory soak: a long run keeps its memory flat, and many runs in one process reuse compilations
without leaking.

Measures:
1. ``hydrostatic`` at dx = 0.04 for ``--steps`` steps, writing a run file: resident memory (RSS, MiB)
   after the first chunk and at the end, and the growth (%); the reference is a growth under 5 %.
2. ``--runs`` dam-break runs (dx = 0.04) of 50 steps in one process, a different coefficient (nu)
   each time, same shapes: the number of compilations of the chunk function (reference: 1) and the
   RSS growth from run 2 on (%).

    python benchmarks/perf/memory_soak.py
    python benchmarks/perf/memory_soak.py --steps 2000 --runs 5   # a quick check

Runtime on the 2-core CPU: about 3 min for the default 20,000 steps and 20 runs (estimate).

Writes ``benchmarks/results/memory_soak.json``.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, write_json  # noqa: E402


def rss_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000, help="steps of the long hydrostatic run")
    ap.add_argument("--runs", type=int, default=20, help="dam-break runs in one process")
    args = ap.parse_args(argv)
    import jax

    jax.config.update("jax_enable_x64", True)
    import jaxmps
    from jaxmps import solver
    from jaxmps.run import driver

    res = {}
    case = jaxmps.make_case("hydrostatic", dx=0.04)
    dt = case.dt
    marks = []
    orig = driver.Progress.update

    def spy(self, done):  # sample RSS after every chunk, through the progress hook
        marks.append((done, rss_mib()))
        return orig(self, done)

    driver.Progress.update = spy
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        run = jaxmps.simulate(case, t_end=args.steps * dt, every=100, out=os.path.join(d, "s.h5"),
                              keep_frames=False, progress=True)
        wall = time.perf_counter() - t0
    driver.Progress.update = orig
    first, last = marks[0][1], marks[-1][1]
    res["long_run"] = {"steps": run.summary["steps"], "wall_s": wall,
                       "rss_after_first_chunk_mib": first, "rss_end_mib": last,
                       "rss_max_mib": max(m for _, m in marks),
                       "growth_percent": 100 * (last - first) / first}

    small = jaxmps.make_case("dam_break", dx=0.04)
    rss = []
    solver.make_chunk.cache_clear()
    for i in range(args.runs):
        prm = small.params.replace(nu=1e-6 * (1 + 0.01 * i))
        jaxmps.simulate(small, t_end=50 * small.dt, every=10, params=prm, keep_frames=False)
        rss.append(rss_mib())
    chunk = solver.make_chunk(small.cfg, small.probes, 10)
    res["many_runs"] = {"runs": args.runs, "compilations": chunk._cache_size(),
                        "rss_run2_mib": rss[1], "rss_last_mib": rss[-1],
                        "growth_percent_from_run2": 100 * (rss[-1] - rss[1]) / rss[1]}
    lr, mr = res["long_run"], res["many_runs"]
    print(f"long run: {lr['steps']} steps in {lr['wall_s']:.0f} s; RSS {lr['rss_after_first_chunk_mib']:.0f} "
          f"MiB after the first chunk -> {lr['rss_end_mib']:.0f} MiB at the end "
          f"({lr['growth_percent']:+.1f} %), max {lr['rss_max_mib']:.0f} MiB")
    print(f"{mr['runs']} runs in one process: {mr['compilations']} compilation(s) of the chunk; RSS "
          f"{mr['rss_run2_mib']:.0f} MiB after run 2 -> {mr['rss_last_mib']:.0f} MiB "
          f"({mr['growth_percent_from_run2']:+.1f} %)")
    write_json(os.path.join(RESULTS, "memory_soak.json"), res, indent=2)


if __name__ == "__main__":
    main()
