"""Traced coefficients: everything a user may tune, differentiate or vmap over.

``Params`` is a pytree whose leaves are 0-d arrays, so changing a value never recompiles and
``jax.grad`` / ``jax.vmap`` work over any of them. Which leaves a pressure model reads is
documented on the model (:mod:`jaxmps.pressure_models`); all models share one ``Params`` type so
that switching models never changes the pytree structure.
"""
from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

#: name -> (default, lower bound, upper bound, units, description). Bounds are inclusive and are
#: checked on the host before compiling (:func:`jaxmps.validation.check_params`).
PARAM_SPECS: dict[str, tuple[float, float, float, str, str]] = {
    "dt": (1.0e-3, 1e-7, 0.1, "s", "time step"),
    "rho": (1000.0, 1.0, 1e5, "kg/m^3", "fluid density"),
    "nu": (1.0e-6, 0.0, 10.0, "m^2/s", "kinematic viscosity"),
    "gx": (0.0, -100.0, 100.0, "m/s^2", "gravity, x component"),
    "gz": (-9.81, -100.0, 100.0, "m/s^2", "gravity, z component"),
    "beta": (0.97, 0.0, 1.0, "-", "free-surface threshold: n* < beta n0 (BP, IP1) or N < beta N0 (IP2)"),
    "relax": (1.0, 0.0, 2.0, "-", "BP source relaxation gamma_r (1 = Koshizuka & Oka 1996)"),
    "alpha": (0.45e-9, 0.0, 1e-5, "1/Pa", "Ikeda compressibility alpha (PPE diagonal + alpha/dt^2)"),
    "surface_spread": (0.0, 0.0, 1.0, "-", "neighbour-centroid check of the surface flag: a flagged "
                       "particle stays surface only if |sum w r_ij| / sum w > surface_spread l0 "
                       "(Khayyer et al. 2009 use 0.2; 0 = off, the study)"),
    "surface_scan": (0.0, 0.0, 4.0, "-", "cone scan of the centroid-checked surface flag: a "
                     "flagged particle with a neighbour within surface_scan l0 inside the 45-degree "
                     "cone about its outward normal is interior (0 = off; <= re_pnd; needs "
                     "surface_spread > 0)"),
    "collision_ratio": (0.5, 0.0, 1.0, "-", "collision distance r_c / l0"),
    "restitution": (0.2, 0.0, 1.0, "-", "collision coefficient of restitution"),
    "a0": (0.096, 0.0, 2.0, "-", "IP1 coefficient of the 0th-order (n^k - n0) term"),
    "a1": (0.96, 0.0, 2.0, "-", "IP1 coefficient of the 1st-order (n^k - n^{k-1}) term"),
    "a2": (0.96, 0.0, 2.0, "-", "IP1 coefficient of the 2nd-order (n* - 2n^k + n^{k-1}) term"),
    "p_hat_weight": (1.0, 0.0, 1.0, "-", "weight theta of the neighbourhood minimum in the pressure "
                     "gradient, p_j - [p_i - theta (p_i - p_hat_i)]: 1 = Koshizuka et al. 1998 (every "
                     "pair repels; damps gravity waves), 0 = the plain p_j - p_i"),
    "grad_correction": (0.0, 0.0, 1.0, "-", "blend kappa of the corrective-matrix pressure gradient "
                        "C_i^-1 <grad p>_i, C_i = d/n0 sum w r r^T / r^2 (exact for linear p on any "
                        "neighbourhood, e.g. the truncated one at the free surface; 0 = off, the study)"),
    "p_art": (100.0, 0.0, 1e5, "Pa", "IP1 artificial pressure"),
    "p_art_cutoff": (0.7, 0.0, 1.0, "-", "IP1 artificial pressure off where n < p_art_cutoff n0"),
    "shift": (0.0, 0.0, 1.0, "-", "particle-shifting strength A: inner fluid particles move by "
              "-A l0^2 grad C per step, velocity corrected (jaxmps.shifting; 0 = off, the study)"),
    "gamma": (0.01, 0.0, 1.0, "-", "IP2 weight of the PND term"),
    "c": (1.001, 1.0, 2.0, "-", "IP2 quasi-compressibility: PPE diagonal multiplier"),
    "df_weight": (1.0, 0.0, 2.0, "-", "IP2 weight of the divergence-free term (1: Tanaka & "
                  "Masunaga; 1 - gamma: polymps)"),
    # wave-maker laws (jaxmps.wavemaker); cases with a paddle set them from their own keys
    "paddle_H": (0.05, 0.0, 10.0, "m", "goring paddle: target solitary-wave height H"),
    "paddle_h": (0.20, 1e-6, 100.0, "m", "goring paddle: still-water depth h"),
    "paddle_A": (0.2309, -100.0, 100.0, "m", "stroke/linear/cycloid paddle: stroke A"),
    "paddle_t0": (1.158, 1e-6, 1e4, "s", "stroke/linear/cycloid paddle: stroke duration t0"),
    # elastic structure (jaxmps.elastic); E > 0 and nu < 0.5 are required (nu = 0.5 is incompressible)
    "E": (1.0e6, 1e-6, 1e13, "Pa", "structure Young's modulus (the study: 1e6)"),
    "poisson": (0.30, -0.99, 0.4999, "-", "structure Poisson ratio nu (< 0.5)"),
    "rho_s": (1000.0, 1.0, 1e5, "kg/m^3", "structure density"),
    "solid_art": (1.0, 0.0, 100.0, "-", "zero-energy-mode coefficient E_a / E (Kondo: 1)"),
}


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Params:
    """Traced physical and model coefficients (SI units, 0-d arrays). See ``PARAM_SPECS``."""

    dt: jax.Array
    rho: jax.Array
    nu: jax.Array
    gx: jax.Array
    gz: jax.Array
    beta: jax.Array
    surface_spread: jax.Array
    surface_scan: jax.Array
    relax: jax.Array
    alpha: jax.Array
    collision_ratio: jax.Array
    restitution: jax.Array
    p_hat_weight: jax.Array
    grad_correction: jax.Array
    a0: jax.Array
    a1: jax.Array
    a2: jax.Array
    p_art: jax.Array
    p_art_cutoff: jax.Array
    shift: jax.Array
    gamma: jax.Array
    c: jax.Array
    df_weight: jax.Array
    paddle_H: jax.Array
    paddle_h: jax.Array
    paddle_A: jax.Array
    paddle_t0: jax.Array
    E: jax.Array
    poisson: jax.Array
    rho_s: jax.Array
    solid_art: jax.Array

    def replace(self, **changes) -> Params:
        return dataclasses.replace(self, **{k: jnp.asarray(v, dtype=getattr(self, k).dtype)
                                            for k, v in changes.items()})

    def to_dict(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name)) for f in dataclasses.fields(self)}


PARAM_NAMES = tuple(f.name for f in dataclasses.fields(Params))
assert set(PARAM_NAMES) == set(PARAM_SPECS)


def make_params(dtype=None, **values: float) -> Params:
    """Build ``Params`` from defaults overridden by ``values`` (unvalidated; see validation)."""
    dtype = dtype or jnp.result_type(float)
    merged = {k: spec[0] for k, spec in PARAM_SPECS.items()}
    merged.update(values)
    return Params(**{k: jnp.asarray(merged[k], dtype=dtype) for k in PARAM_NAMES})
