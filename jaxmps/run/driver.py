"""Host-side drivers: ``simulate`` (chunks, output, progress, capacity growth) and the pure,
differentiable ``rollout``.

``simulate`` runs compiled chunks of ``lax.scan``; between chunks it checks the status bits,
grows an overflowing neighbour or cell capacity and redoes the chunk (never dropping pairs),
writes frames and probe samples to the run file, and updates the progress bar. A fatal bit
(NaN, CG failure, particle out of the domain, Courant limit) stops the run with a
:class:`SimulationError` after the output up to the last good chunk has been written.
"""
from __future__ import annotations

import json
import math
import sys
import time as _time
from importlib import metadata

import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from jaxmps.cases.registry import Case, regrow
from jaxmps.core.state import GROWABLE, status_message
from jaxmps.core.validation import check_compiled
from jaxmps.numerics.ppe import check_coarse_layout
from jaxmps.run.io import Run, RunWriter
from jaxmps.solver import make_chunk, scan_steps


def _version() -> str:
    try:
        return metadata.version("jaxmps")
    except metadata.PackageNotFoundError:
        return "0.0.0+unknown"


#: per-step diagnostics recorded beside the probes, with their run-file dtypes
DIAGNOSTICS = {"cg_iterations": "i4", "cg_residual": "f8", "courant": "f8",
               "max_neighbors": "i4", "n_active": "i4"}


class SimulationError(RuntimeError):
    """A run that failed numerically; ``step``, ``time`` and ``bits`` say where and why."""

    def __init__(self, message: str, step: int, time: float, bits: int, run: Run | None = None):
        super().__init__(message)
        self.step, self.time, self.bits, self.run = step, time, bits, run


class Progress:
    """A one-line progress bar on stderr (tqdm): steps done of the total, simulated time, steps/s
    and the estimated time left. ``enabled=False`` is the quiet mode (nothing is written)."""

    def __init__(self, total: int, dt: float, enabled: bool = True, stream=None, initial: int = 0):
        self.dt = dt
        self.bar = tqdm(total=total, initial=initial, unit="step", disable=not enabled,
                        file=stream or sys.stderr, mininterval=0.25, dynamic_ncols=True,
                        bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} steps  t={postfix}  "
                                   "{rate_fmt}  ETA {remaining}")
        self.bar.set_postfix_str(f"{initial * dt:.3f} s", refresh=False)

    def update(self, done: int) -> None:
        self.bar.set_postfix_str(f"{done * self.dt:.3f} s", refresh=False)
        self.bar.update(done - self.bar.n)

    def close(self) -> None:
        self.bar.close()


def _chunk_length(every: int, cap: int = 200) -> int:
    """Largest divisor of ``every`` not above ``cap``: frames fall on chunk ends."""
    return max(d for d in range(1, min(every, cap) + 1) if every % d == 0)


def _probe_info(case: Case) -> dict[str, dict[str, str]]:
    return {p.name: {"units": p.units, "description": p.description} for p in case.probes}


def simulate(case: Case, t_end: float | None = None, *, params=None, out: str | None = None,
             every: int | None = None, progress: bool = False, keep_frames: bool = True,
             max_growth: int = 6, checkpoint_every: int = 10) -> Run:
    """Run ``case`` to ``t_end`` (s) on the host driver.

    Args:
      case: from :func:`jaxmps.make_case`.
      t_end: simulated time, s (default ``case.t_end``).
      params: traced parameters (default ``case.params``).
      out: HDF5 run file to write (and ``.xdmf`` beside it); None writes nothing.
      every: save a frame every ``every`` steps (default: about 50 frames). Probes and
        diagnostics are recorded every step.
      progress: show a progress bar on stderr.
      keep_frames: also keep frames in memory in the returned Run.
      max_growth: how many times a capacity may grow before the run fails.
      checkpoint_every: write a checkpoint of the full state every this many frames (and at
        the end), from which :func:`resume` continues a killed run.

    Returns:
      Run with probes, diagnostics, frames and summary; ``run.state`` is the final state.

    Raises:
      SimulationError: a numerical failure (the output up to the last good chunk is written).
    """
    params = case.params if params is None else params
    check_compiled(case.cfg, params)
    check_coarse_layout(case.state.coarse, case.cfg)  # before anything is traced
    t_end = case.t_end if t_end is None else t_end
    n_steps, every = frame_plan(t_end, float(params.dt), every)
    writer = None
    if out is not None:
        writer = _writer(out, case, params, n_steps, every, checkpoint_every)
    return _drive(case, case.cfg, case.state, params, n_steps, every, writer, progress,
                  keep_frames, max_growth, checkpoint_every)


def frame_plan(t_end: float, dt: float, every: int | None = None) -> tuple[int, int]:
    """(n_steps, every) of a run to ``t_end`` (s) at step ``dt`` (s): round(t_end / dt) steps (at
    least one) and a frame every ``every`` steps, by default about 50 frames."""
    n_steps = max(1, int(round(t_end / dt)))
    return n_steps, every or max(1, n_steps // 50)


def _writer(path, case, params, n_steps, every, checkpoint_every):
    dt = float(params.dt)
    shapes = {p.name: tuple(np.shape(p(case.state, case.cfg))) for p in case.probes}
    resume_info = {"case": case.name, "overrides": case.overrides,
                   "dtype": str(case.state.position.dtype), "params": params.to_dict(),
                   "n_steps": n_steps, "every": every, "checkpoint_every": checkpoint_every}
    return RunWriter(path, case=case.name, model=case.cfg.model.name, settings=case.settings,
                     kind=np.asarray(case.state.kind), probe_info=_probe_info(case),
                     probe_shapes=shapes, diagnostics=DIAGNOSTICS,
                     dx=case.cfg.l0, dt=dt, t_end=n_steps * dt, version=_version(),
                     resume_info=resume_info, state=case.state)


class _Recorder:
    """Frames and per-step samples of one run, in memory and (with a writer) in its run file."""

    def __init__(self, case, writer, keep_frames: bool, prior=None):
        self.case, self.writer, self.keep = case, writer, keep_frames
        self.frames = {k: [] for k in ("time", "position", "velocity", "pressure", "active",
                                       "surface")}
        self.samples: dict[str, list] = {}
        if prior is not None:  # what a resumed run had written before its checkpoint
            for k, (_, v) in prior["probes"].items():
                self.samples.setdefault(k, []).append(v)
            if prior["probes"]:
                self.samples["time"] = [next(iter(prior["probes"].values()))[0]]
            for k, v in prior["diagnostics"].items():
                self.samples.setdefault(k, []).append(v)
            if keep_frames:
                for k in self.frames:
                    self.frames[k].extend(list(prior["frames"][k]))

    def frame(self, s) -> None:
        arrs = dict(time=float(s.time), position=np.asarray(s.position),
                    velocity=np.asarray(s.velocity), pressure=np.asarray(s.pressure),
                    active=np.asarray(s.active), surface=np.asarray(s.surface))
        if self.writer:
            self.writer.add_frame(**arrs)
        if self.keep:
            for k, v in arrs.items():
                self.frames[k].append(v)

    def add(self, outputs, n: int) -> None:
        probe = {p.name: np.asarray(outputs[p.name])[:n] for p in self.case.probes}
        diag = {k: np.asarray(outputs[k])[:n] for k in DIAGNOSTICS}
        t = np.asarray(outputs["time"], np.float64)[:n]
        if self.writer:
            self.writer.add_samples(t, probe, diag)
        for k, v in {**probe, **diag, "time": t}.items():
            self.samples.setdefault(k, []).append(v)

    def concatenated(self) -> dict[str, np.ndarray]:
        return {k: np.concatenate(v) if v else np.zeros(0) for k, v in self.samples.items()}


def _summary(case, cfg, state, cat, timing, growths, error, start_step, length, prior) -> dict:
    """The run summary: particles, steps, timing, solver statistics, probe extremes."""
    wall, compile_s = timing
    steps_here = int(state.step) - start_step
    iters = cat.get("cg_iterations", np.zeros(0))
    return {
        "particles": case.kind_counts(), "steps": int(state.step),
        "simulated_time": float(state.time), "wall_time_s": wall, "first_chunk_s": compile_s,
        "ms_per_step": 1e3 * (wall - compile_s) / max(steps_here - length, 1)
        if steps_here > length else 1e3 * wall / max(steps_here, 1),
        "cg_iterations_mean": float(np.mean(iters)) if iters.size else 0.0,
        "cg_iterations_max": int(np.max(iters)) if iters.size else 0,
        "courant_max": float(np.max(cat["courant"])) if cat.get("courant", np.zeros(0)).size else 0.0,
        "max_neighbors": cfg.max_neighbors, "cell_capacity": cfg.cell_capacity,
        "capacity_growths": growths,
        "removed_particles": int(np.sum(np.asarray(case.state.active)))
        - int(np.sum(np.asarray(state.active))),
        "status": 0 if error is None else error[0],
        "resumed_from_step": None if prior is None else start_step,
        "probe_extremes": {p.name: [float(np.min(cat[p.name])), float(np.max(cat[p.name]))]
                           for p in case.probes if cat.get(p.name, np.zeros(0)).size},
    }


def _drive(case, cfg, state, params, n_steps, every, writer, progress, keep_frames, max_growth,
           checkpoint_every, prior=None):
    """The chunk loop shared by :func:`simulate` and :func:`resume`: run compiled chunks, grow
    the capacities an overflow names and redo the chunk, record samples and frames, checkpoint."""
    length = _chunk_length(every)
    rec = _Recorder(case, writer, keep_frames, prior)
    wall0 = _time.perf_counter()
    compile_s, growths, error = 0.0, 0, None
    done = start_step = int(state.step)
    bar = Progress(n_steps, float(params.dt), enabled=progress, initial=done)
    if prior is None:
        rec.frame(state)
    frames_since_ckpt = 0
    try:
        while done < n_steps:
            n_valid = min(length, n_steps - done)
            chunk = make_chunk(cfg, case.probes, length)
            t0 = _time.perf_counter()
            new, outputs = chunk(state, params, jnp.int32(n_valid))
            bits = int(new.status)
            if done == start_step and growths == 0:
                compile_s = _time.perf_counter() - t0  # first call: compile + one chunk
            if bits & GROWABLE:
                growths += 1
                if growths > max_growth:
                    error = (bits, int(state.step), float(state.time))
                    break
                cfg, state = regrow(cfg, state, bits)
                continue
            taken = int(new.step) - int(state.step)
            if bits:
                rec.add(outputs, max(taken - 1, 0))
                error = (bits, int(new.step), float(new.time))
                break
            rec.add(outputs, taken)
            state = new
            done += taken
            if int(state.step) % every == 0 or done == n_steps:
                rec.frame(state)
                frames_since_ckpt += 1
            if writer:
                if frames_since_ckpt >= checkpoint_every or done == n_steps:
                    writer.checkpoint(state, cfg)
                    frames_since_ckpt = 0
                else:
                    writer.flush()
            bar.update(done)
    finally:
        bar.close()
    cat = rec.concatenated()
    summary = _summary(case, cfg, state, cat, (_time.perf_counter() - wall0, compile_s), growths,
                       error, start_step, length, prior)
    run = Run(case=case.name, model=cfg.model.name, settings=case.settings,
              probes={p.name: (cat.get("time", np.zeros(0)), cat.get(p.name, np.zeros(0)))
                      for p in case.probes},
              probe_info=_probe_info(case),
              diagnostics={k: cat.get(k, np.zeros(0)) for k in DIAGNOSTICS},
              frames={k: np.asarray(v) for k, v in rec.frames.items()} if keep_frames else {},
              kind=np.asarray(case.state.kind), summary=summary,
              path=writer.path if writer else None, state=state)
    if writer:
        writer.close(summary, complete=error is None)
    if error is not None:
        bits, step, t = error
        msg = f"run failed at step {step} (t = {t:.4f} s): {status_message(bits)}"
        if bits & GROWABLE and growths > max_growth:
            msg += f" (capacity grew {max_growth} times without fitting)"
        if writer:
            msg += f"; output up to the last good frame is in {writer.path}"
        raise SimulationError(msg, step, t, bits, run)
    return run


def resume(path: str, *, progress: bool = False, keep_frames: bool = False,
           max_growth: int = 6) -> Run:
    """Continue a run that was killed or crashed, from the last checkpoint in its run file.

    The file is rewritten with everything up to the checkpoint (frames and probe samples written
    after it are dropped and computed again), then the run continues to its original end. On the
    same machine the result equals the uninterrupted run's: the state, neighbour table and
    capacities are restored exactly (a multigrid coarse level, whose grids run files do not
    store, is rebuilt at the first step: the result then agrees to the CG tolerance).

    Raises:
      RunFileError: the file is missing, not a run file, damaged, or has no checkpoint.
    """
    from jaxmps.cases.registry import make_case
    from jaxmps.core.params import make_params
    from jaxmps.core.state import NeighborList, ParticleState
    from jaxmps.run.io import RunFileError, read_checkpoint

    ck = read_checkpoint(path)
    try:
        info = json.loads(ck["attrs"]["resume"])
        dtype = jnp.dtype(info["dtype"])
        overrides = dict(info["overrides"])
        if "div_correction" not in info["params"]:
            # written before the density measure was a choice: it used the PND, and keeps it
            overrides.setdefault("density", "pnd")
        case = make_case(info["case"], dtype=dtype, **overrides)
        params = make_params(dtype=dtype, **info["params"])
    except (KeyError, ValueError, TypeError) as e:
        raise RunFileError(f"{path!r} does not describe a resumable run ({e})") from None
    cfg = case.cfg.replace(max_neighbors=ck["max_neighbors"], cell_capacity=ck["cell_capacity"])
    arr = ck["state"]
    from jaxmps.numerics.ppe import CoarseLevel
    from jaxmps.solid.elastic import SolidState

    def nested(name, cls):  # the inverse of io.state_arrays' "name.field" flattening
        fields = {k[len(name) + 1:]: jnp.asarray(v) for k, v in arr.items()
                  if k.startswith(name + ".")}
        return cls(**fields) if fields else None

    state = ParticleState(nbr=nested("nbr", NeighborList), solid=nested("solid", SolidState),
                          coarse=nested("coarse", CoarseLevel), **{
        k: jnp.asarray(v) for k, v in arr.items() if "." not in k})
    if state.kind.shape != case.state.kind.shape or bool(jnp.any(state.kind != case.state.kind)):
        raise RunFileError(
            f"{path!r} stores its particles in another slot order than this jaxmps builds for "
            f"the case (it was written by an older version, which kept dummies among the walls): "
            "it cannot be resumed; rerun the case from t = 0")
    if (state.nbr.near_count is None or state.nbr.kind is None
            or state.nbr.idx.shape[0] != cfg.rows):
        # a run file from before the near-first table with kinds (or with a row per slot): the
        # same pairs rebuilt where the table was built (results agree to rounding)
        from jaxmps.cases.registry import build_neighbors
        state = state.replace(nbr=build_neighbors(state.nbr.ref_position, state.active, cfg,
                                             state.kind)[0])
    if state.coarse is not None:
        from jaxmps.numerics.ppe import same_layout, stale_coarse_level
        blank = stale_coarse_level(cfg.rows, cfg.coarse_capacity, cfg.coarse_levels, cfg.dim)
        if not same_layout(state.coarse, blank):
            # a level over other rows, or a multigrid one (its grids are not stored): the next
            # step builds one
            state = state.replace(coarse=blank)
    tmp = path + ".resume.tmp"
    writer = _writer(tmp, case, params, info["n_steps"], info["every"], info["checkpoint_every"])
    fr = ck["frames"]
    for i in range(len(fr["time"])):
        writer.add_frame(fr["time"][i], fr["position"][i], fr["velocity"][i], fr["pressure"][i],
                         fr["active"][i], fr["surface"][i])
    if ck["probes"]:
        t = next(iter(ck["probes"].values()))[0]
        writer.add_samples(t, {k: v for k, (_, v) in ck["probes"].items()}, ck["diagnostics"])
    writer.checkpoint(state, cfg)
    writer.rename(path)  # the old file is replaced only by a complete, checkpointed copy
    return _drive(case, cfg, state, params, info["n_steps"], info["every"], writer, progress,
                  keep_frames, max_growth, info["checkpoint_every"], prior=ck)


def rollout(case: Case, params, n_steps: int, *, chunk: int = 16, state=None,
            checkpoint: bool = True, window: int | None = None) -> dict[str, jax.Array]:
    """Pure, jit-compatible and differentiable rollout of ``n_steps`` steps.

    The steps are grouped into chunks of ``chunk`` steps; each chunk is wrapped in
    ``jax.checkpoint`` so reverse-mode memory is (n_steps / chunk) states plus one chunk's
    per-step residuals (about 33 MB per step for the dam break at dx = 0.02, ~1,400 particles:
    a 1,000-step gradient needs ~0.6 GB of XLA buffers at the default chunk = 16; see
    ``benchmarks/perf/bench_gradient.py``). Forward-only use is unaffected by ``chunk``.
    Neighbour indices, surface flags and collision triggers are discrete and carry no gradient
    (``stop_gradient``); the pressure solve is differentiated through its adjoint linear solve
    (``lax.custom_linear_solve``, CG to the same ``cg_tol``), never by unrolling CG.

    Args:
      case: static structure and initial state (``state`` overrides the latter).
      params: traced :class:`~jaxmps.params.Params`.
      n_steps: number of steps (static).
      window: cut the gradient every ``window`` steps (windowed sensitivities for chaotic
        flows, see :func:`rollout_static`); None = the exact gradient through every step.

    Returns:
      dict name -> (n_steps, ...) arrays: every probe, the diagnostics, ``time``, and
      ``status`` (the status bits after each step; nonzero means the rollout stopped there).
      Capacities do not grow inside a rollout: check ``status`` (or use ``simulate``).
    """
    s0 = case.state if state is None else state
    check_coarse_layout(s0.coarse, case.cfg)  # shapes only: also under an outer jit
    return rollout_static(case.cfg, case.probes, s0, params, n_steps,
                          chunk=chunk, checkpoint=checkpoint, window=window)


def rollout_static(cfg, probes, s0, params, n_steps: int, *, chunk: int = 16,
                   checkpoint: bool = True, window: int | None = None) -> dict[str, jax.Array]:
    """:func:`rollout` from its static parts (config and probes) and the initial state
    ``s0``: for compiled functions cached on the static parts, which take the state as an
    argument (``ensemble``, ``calibration``).

    ``window`` (steps) cuts the gradient at every multiple of ``window`` steps: the state entering
    a window is a constant to differentiation (``jax.lax.stop_gradient``), so the derivative of a
    trace sample with respect to ``params`` is its sensitivity within its own window only (multiple
    shooting without continuity constraints; the values are unchanged). The chunk is then the
    largest divisor of ``window`` not above ``chunk``."""
    if window is not None:
        if window < 1:
            raise ValueError(f"window={window}: need at least one step per window")
        chunk = max(d for d in range(1, min(chunk, window) + 1) if window % d == 0)
    length = min(chunk, n_steps)
    n_chunks = math.ceil(n_steps / length)
    per_window = None if window is None else window // length

    def one_chunk(s, c):
        if per_window is not None:
            cut = (c % per_window) == 0
            s = jax.tree_util.tree_map(
                lambda a: jnp.where(cut, jax.lax.stop_gradient(a), a)
                if jnp.issubdtype(a.dtype, jnp.inexact) else a, s)
        n_valid = jnp.minimum(length, n_steps - c * length)
        return scan_steps(s, params, cfg, probes, length, n_valid)

    body = jax.checkpoint(one_chunk) if checkpoint else one_chunk
    _, outs = jax.lax.scan(body, s0, jnp.arange(n_chunks))
    return jax.tree_util.tree_map(lambda a: a.reshape((-1,) + a.shape[2:])[:n_steps], outs)
