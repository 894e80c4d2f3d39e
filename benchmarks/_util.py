"""Helpers shared by the benchmark scripts in ``perf/``, ``validation/`` and ``studies/``.

Each script puts this folder on ``sys.path`` in its first lines, so ``python benchmarks/<dir>/<script>.py``
works from any working directory (jaxmps itself must be importable: ``pip install -e .``).

The command-line convention of every script (the ``jaxmps run`` CLI's, ``jaxmps/cli.py``):

- ``--set KEY=VALUE [KEY=VALUE ...]`` (repeatable): case and solver keys (``jaxmps cases --keys CASE``),
  over the script's own defaults; :func:`parse_set` reads them.
- ``--preset NAME[,NAME]`` where a script builds one case from the user's keys: a published experiment
  or named solver settings (``jaxmps cases``); ``--set`` keys override it.
- ``--sweep KEY=V1,V2[,...] [KEY=...]``: the case keys a script loops over (one run per value).
- ``--variants model[:key=value,...] ...``: whole key sets compared side by side.
- A key ``SCOPE.KEY=VALUE`` (e.g. ``bp.dt=1e-3``, ``buchner.dx=0.02``) applies to one part of a script
  only, as its docstring says (:func:`scoped`).

Results go to :data:`RESULTS` (``benchmarks/results/``, ignored by git except ``results/cited/``).
"""
from __future__ import annotations

import json
import os
import subprocess

HERE = os.path.dirname(os.path.abspath(__file__))
#: benchmarks/results/: where every script writes its JSON
RESULTS = os.path.join(HERE, "results")
#: the repository root
ROOT = os.path.dirname(HERE)


def commit() -> str:
    """Short hash of the checked-out commit, for the JSON results ("unknown" outside git)."""
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, cwd=HERE).stdout.strip()
    except OSError:
        return "unknown"


def _number(value: str):
    """A number where ``value`` reads as one, else the string (make_case parses and checks it)."""
    try:
        return float(value)
    except ValueError:
        return value


def parse_set(items) -> dict:
    """``--set KEY=VALUE ...`` -> {key: value}: a number where VALUE reads as one, else the string
    (a string key such as ``lattice=hex`` or ``paddle_law=goring``; a list such as ``gauges=1,3,4``
    stays a string, which ``jaxmps.make_case`` splits). Later items win."""
    out = {}
    for item in items or ():
        key, eq, value = item.partition("=")
        if not eq or not key.strip():
            raise SystemExit(f"--set {item!r} must be KEY=VALUE")
        out[key.strip()] = _number(value.strip())
    return out


def parse_sweep(items, defaults: dict | None = None, allowed=None) -> dict:
    """``--sweep KEY=V1,V2 ...`` -> {key: [values]} over ``defaults`` (values numbers where they
    read as one). ``allowed``: the keys the script sweeps; another key is an error."""
    out = {k: list(v) for k, v in (defaults or {}).items()}
    for item in items or ():
        key, eq, values = item.partition("=")
        key = key.strip()
        if not eq or not key:
            raise SystemExit(f"--sweep {item!r} must be KEY=V1,V2,...")
        if allowed is not None and key not in allowed:
            raise SystemExit(f"--sweep {key}: this script sweeps {', '.join(allowed)}")
        out[key] = [_number(v.strip()) for v in values.split(",") if v.strip()]
    return out


def scoped(keys: dict, scope: str) -> dict:
    """The keys of one part of a script: the plain keys of ``keys`` (no dot), then those written
    ``scope.KEY`` with the scope removed (they win). Keys of other scopes are left out."""
    out = {k: v for k, v in keys.items() if "." not in k}
    prefix = scope + "."
    out.update({k[len(prefix):]: v for k, v in keys.items() if k.startswith(prefix)})
    return out


def parse_variant(spec: str, model: str | None = None) -> tuple[str | None, dict[str, str]]:
    """``model[:key=value,key=value]`` -> (model, {key: value}); ``key=value,...`` without a model
    and ``-`` (no keys) give ``model`` (a key ``model=...`` among them wins). Values stay strings,
    which ``jaxmps.make_case`` parses and validates."""
    if spec == "-":
        return model, {}
    if ":" in spec:
        model, _, text = spec.partition(":")
    elif "=" in spec:
        text = spec
    else:
        return spec, {}
    keys = dict(k.split("=", 1) for k in text.split(",") if k)
    return keys.pop("model", model), keys


def add_set(ap, defaults: dict | None = None, help: str = "case keys") -> None:
    """``--set KEY=VALUE [KEY=VALUE ...]`` (repeatable), the ``jaxmps run`` convention."""
    shown = " ".join(f"{k}={v}" for k, v in (defaults or {}).items())
    ap.add_argument("--set", nargs="+", action="extend", default=[], metavar="KEY=VALUE",
                    help=f"{help} (jaxmps cases --keys CASE)" + (f"; defaults: {shown}" if shown else ""))


def add_preset(ap) -> None:
    """``--preset NAME[,NAME]``, as ``jaxmps run`` takes it."""
    ap.add_argument("--preset", help="a published experiment or named solver settings (jaxmps cases), "
                                     "several joined by commas; --set keys override them")


def add_sweep(ap, defaults: dict) -> None:
    """``--sweep KEY=V1,V2 ...``: the keys (and their default values) a script loops over."""
    shown = " ".join(f"{k}={','.join(str(x) for x in v)}" for k, v in defaults.items() if v)
    ap.add_argument("--sweep", nargs="+", action="extend", default=[], metavar="KEY=V1,V2",
                    help=f"values to loop over, one run each; keys: {', '.join(defaults)}"
                         + (f"; defaults: {shown}" if shown else ""))


def case_keys(args, defaults: dict, case: str | None = None) -> dict:
    """The script's ``defaults``, then the keys of ``--preset`` (when the script has one), then
    ``--set``: the keyword arguments of ``jaxmps.make_case(case, ...)``."""
    keys = dict(defaults)
    if getattr(args, "preset", None):
        from jaxmps.cases import preset_keys

        keys.update(preset_keys(case, args.preset))
    keys.update(parse_set(args.set))
    return keys


def write_json(path: str, results, **dump) -> None:
    """Write a benchmark's machine-readable results (creating the folder) and say where."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as f:
        json.dump(results, f, **{"indent": 1, **dump})
    print(f"wrote {path}")


def run_to(chunk, state, params, t0: float, length: int):
    """``state`` advanced by ``chunk`` (a :func:`jaxmps.solver.make_chunk` of ``length`` steps) to
    simulated time ``t0`` (s). Exits with the status when the run fails on the way: a stopped
    chunk takes no step, so a plain ``while time < t0`` loop would spin for ever."""
    import jax.numpy as jnp

    while float(state.time) < t0:
        state, _ = chunk(state, params, jnp.int32(length))
        if int(state.status):
            raise SystemExit(f"the run to t0 = {t0:g} s stopped at t = {float(state.time):.4f} s: "
                             f"status {int(state.status)}")
    return state


def alternate(calls: dict, reps: int, steps: int):
    """Time every ``calls[name]()`` (a jitted scan of ``steps`` steps, returning (state, outputs))
    once per round, ``reps`` rounds, the calls alternating so that each sees the machine's drift
    alike. Returns ({name: wall ms/step per round}, {name: CPU ms/step per round}, {name: the last
    outputs}); the CPU time is that of all threads, blind to time stolen by other tenants, which
    wall time is not."""
    import time

    import jax

    wall = {k: [] for k in calls}
    cpu = {k: [] for k in calls}
    last = {}
    for _ in range(reps):
        for k, call in calls.items():
            t, c = time.perf_counter(), time.process_time()
            last[k] = jax.block_until_ready(call())
            wall[k].append(1e3 * (time.perf_counter() - t) / steps)
            cpu[k].append(1e3 * (time.process_time() - c) / steps)
    return wall, cpu, last


def ppe_system(state, cfg, prm):
    """The PPE of ``state`` as the step builds it (Laplacian weights over fluid and walls, inner
    rows from the state's surface flags, the PND as right-hand side; packed where
    ``cfg.ppe_pack``): for timing a matvec or a CG iteration alone."""
    from jaxmps.core.state import Kind, Surface
    from jaxmps.numerics import operators as ops
    from jaxmps.numerics import ppe

    # the PPE members as the step starts (jaxmps.solver.phases.start): active fluid and walls
    member = state.active & ((state.kind == Kind.FLUID) | (state.kind == Kind.WALL))
    pairs = ops.make_pairs(state.position, state.nbr, state.active)
    w = ops.weight(pairs, cfg.re_lap * cfg.l0, member)
    inner = member & (state.surface == Surface.INNER)
    a_lap = 2 * cfg.dim / (cfg.lam * cfg.n0_lap)
    system = ppe.assemble_system(state.nbr.idx, w, inner, member, state.pnd, prm.rho, prm.alpha,
                                 prm.dt, a_lap)
    return ppe.compact(system, cfg.ppe_width)[0] if cfg.ppe_pack else system  # as the step does
