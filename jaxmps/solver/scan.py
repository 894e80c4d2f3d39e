"""Chunked scans of the step: ``length`` steps with no host round-trip, skipping every step after
an error bit is set so that the host sees the state at the failing step."""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from jaxmps.core.config import StaticConfig
from jaxmps.core.state import ParticleState
from jaxmps.solver.forward import step


def diagnostics(state: ParticleState) -> dict[str, jax.Array]:
    """Per-step solver diagnostics recorded beside the probes."""
    return {
        "cg_iterations": state.cg_iterations,
        "cg_residual": state.cg_residual,
        "courant": state.courant,
        "max_neighbors": jnp.max(state.nbr.count),
        "n_active": jnp.sum(state.active).astype(jnp.int32),
        "status": state.status,
    }


def scan_steps(state, prm, cfg, probes, length, n_valid=None):
    """Scan ``length`` steps; returns (final state, per-step outputs).

    Steps with index >= ``n_valid`` (a traced int) or after an error bit is set are skipped, so a
    single compiled chunk length serves every chunk of a run, the last one included.
    Outputs: dict with one entry per probe name and per :func:`diagnostics` key, leading axis
    ``length``, plus ``time``.
    """
    n_valid = length if n_valid is None else n_valid

    def body(s, i):
        go = (i < n_valid) & (s.status == 0)
        s = jax.lax.cond(go, lambda t: step(t, prm, cfg), lambda t: t, s)
        out = {p.name: p(s, cfg) for p in probes}
        out.update(diagnostics(s))
        out["time"] = s.time
        return s, out

    return jax.lax.scan(body, state, jnp.arange(length))


@functools.lru_cache(maxsize=64)
def make_chunk(cfg: StaticConfig, probes: tuple, length: int):
    """Jitted ``chunk(state, params, n_valid) -> (state, outputs)``, cached per configuration
    so that every run, test and notebook cell with the same shapes reuses one compilation."""

    @jax.jit
    def chunk(state, prm, n_valid):
        return scan_steps(state, prm, cfg, probes, length, n_valid)

    return chunk
