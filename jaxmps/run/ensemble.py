"""Parameter studies: one compiled ``vmap`` of the rollout over a batch of coefficient sets,
sharded across devices when there are several.

``grid(params, a0=[...], a1=[...])`` builds the batch (the Cartesian product, leading axis B);
``ensemble(case, batch, n_steps)`` runs it. With D > 1 devices the batch axis is split over a 1-D
``jax.sharding.Mesh`` (axis name ``"ensemble"``) and XLA partitions the vmapped computation, one
code path for one or many devices; B is padded to a multiple of D by repeating the last member
(the padding is dropped from the result). On one host, CPU "devices" for testing come from
``XLA_FLAGS=--xla_force_host_platform_device_count=D``.

Across several machines, start every process with ``jax.distributed.initialize()`` (JAX's own
multi-host runtime; coordinator address, process count and id from the cluster environment or
arguments), then call ``ensemble(..., devices=jax.devices())``: ``jax.devices()`` then lists the
devices of every process, the mesh spans them all, and each process holds its shard of the
result (``jax.experimental.multihost_utils.process_allgather`` collects it on every host).
"""
from __future__ import annotations

import functools
import itertools
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from jaxmps.core.params import PARAM_NAMES, Params
from jaxmps.core.validation import ConfigError, check_compiled


def grid(params: Params, **axes: Sequence[float]) -> tuple[Params, dict[str, np.ndarray]]:
    """Cartesian product of coefficient values as a batched ``Params``.

    Args:
      params: the base coefficients (every leaf not in ``axes`` is broadcast).
      axes: name -> values, e.g. ``a0=[0.05, 0.1], a1=[0.5, 1.0]``.

    Returns:
      (batch, coords): ``batch`` has leaves of shape (B,), B = product of the axis lengths, in
      C order (the last axis varies fastest); ``coords[name]`` is the (B,) value of each member.
    """
    unknown = set(axes) - set(PARAM_NAMES)
    if unknown:
        raise ConfigError(f"grid over unknown coefficients {sorted(unknown)}")
    names = list(axes)
    combos = np.array(list(itertools.product(*[np.asarray(axes[k], float) for k in names])))
    b = len(combos)
    coords = {k: combos[:, i] for i, k in enumerate(names)}
    leaves = {}
    for k in PARAM_NAMES:
        base = getattr(params, k)
        leaves[k] = (jnp.asarray(coords[k], base.dtype) if k in coords
                     else jnp.broadcast_to(base, (b,)))
    return Params(**leaves), coords


def batch_size(batch: Params) -> int:
    sizes = {int(np.shape(getattr(batch, k))[0]) for k in PARAM_NAMES}
    if len(sizes) != 1:
        raise ValueError(f"batched Params leaves disagree in length: {sorted(sizes)}")
    return sizes.pop()


@functools.lru_cache(maxsize=16)
def _compiled(cfg, probes, n_steps, chunk, checkpoint):
    from jaxmps.run.driver import rollout_static

    axis = "ensemble"
    cfg_b = cfg.replace(batch_axis=axis)  # shared rebuild decisions (StaticConfig.batch_axis)

    def run(state, p):
        return rollout_static(cfg_b, probes, state, p, n_steps, chunk=chunk,
                              checkpoint=checkpoint)

    return jax.jit(jax.vmap(run, in_axes=(None, 0), axis_name=axis))


def ensemble(case, batch: Params, n_steps: int, *, chunk: int = 50, checkpoint: bool = False,
             devices: Sequence | None = None, max_growth: int = 4) -> dict[str, jax.Array]:
    """Run ``case`` for every member of ``batch`` as one compiled, vmapped rollout.

    Args:
      case: the case (static structure and initial state, shared by every member).
      batch: ``Params`` with leaves of shape (B,) (see :func:`grid`).
      n_steps: steps per member (static).
      chunk, checkpoint: as in :func:`~jaxmps.driver.rollout` (checkpointing only matters
        under a gradient).
      devices: devices to shard the batch over (default ``jax.devices()``; one device = no
        sharding).
      max_growth: when a member stops on a neighbour-table or cell-list overflow (capacities are
        static inside the compiled rollout), the capacities named by the members' bits grow
        1.5x and the whole batch runs again, as :func:`~jaxmps.driver.simulate` does per chunk;
        at most this many times.

    Returns:
      dict name -> (B, n_steps, ...) arrays: every probe, the diagnostics, ``time`` and
      ``status`` per member (a nonzero status means that member stopped at that step; the
      others are unaffected).
    """
    from jaxmps.cases.registry import regrow
    from jaxmps.core.state import GROWABLE

    cfg, state = case.cfg, case.state
    check_compiled(cfg, batch)
    for attempt in range(max_growth + 1):
        out = _run_batch(cfg, case.probes, state, batch, n_steps, chunk, checkpoint,
                         devices)
        bits = int(np.bitwise_or.reduce(np.asarray(out["status"])[:, -1]))
        if not bits & GROWABLE or attempt == max_growth:
            return out
        cfg, state = regrow(cfg, state, bits & GROWABLE)


def _run_batch(cfg, probes, state, batch, n_steps, chunk, checkpoint, devices):
    devices = list(jax.devices() if devices is None else devices)
    b = batch_size(batch)
    fn = _compiled(cfg, probes, n_steps, chunk, checkpoint)
    if len(devices) == 1:
        return fn(state, batch)
    d = len(devices)
    pad = (-b) % d
    if pad:
        batch = jax.tree_util.tree_map(
            lambda a: jnp.concatenate([a, jnp.repeat(a[-1:], pad, axis=0)]), batch)
    mesh = Mesh(np.array(devices), ("ensemble",))
    sharded = jax.device_put(batch, NamedSharding(mesh, PartitionSpec("ensemble")))
    out = fn(state, sharded)
    return jax.tree_util.tree_map(lambda a: a[:b], out) if pad else out


__all__ = ["batch_size", "ensemble", "grid"]


def realisation_steps(dt: float, n: int, spread: float = 0.02) -> list[float]:
    """Time steps of ``n`` realisations of one run, s: dt (1 + spread (k / (n - 1) - 1/2)),
    k = 0 .. n - 1, evenly over +-spread/2 about ``dt`` (``[dt]`` for n = 1).

    A step 1 % off leaves a wave's physics alone (the flume's readings do not move with it
    beyond their scatter, ``docs/results/solitary_wave.md``) but gives each run its own
    realisation of the still water's chaotic particle noise, which is what sets a single
    gauge reading's scatter. ``spread`` must lie in (0, 0.2]; otherwise, or for n < 1,
    :class:`~jaxmps.validation.ConfigError` (a ValueError)."""
    if n < 1:
        raise ConfigError(f"{n} realisations: need at least 1")
    if not 0.0 < spread <= 0.2:
        raise ConfigError(f"spread {spread:g} must lie in (0, 0.2]: steps within +-10 % of dt "
                          "(1-2 % gives the runs their own noise and leaves the physics alone)")
    if n == 1:
        return [float(dt)]
    return [float(dt) * (1.0 + spread * (k / (n - 1) - 0.5)) for k in range(n)]
