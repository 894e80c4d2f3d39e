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

from jaxmps.core.validation import Key

#: every traced coefficient: default, inclusive bounds (checked on the host by ``Key.parse`` when
#: ``make_case`` builds a case), SI units and what it is; the one schema of
#: ``Params``, also the keys ``make_case`` accepts for them
PARAM_SPECS: dict[str, Key] = {
    "dt": Key(0.001, lo=1e-07, hi=0.1, units="s", description="time step"),
    "rho": Key(1000.0, lo=1.0, hi=100000.0, units="kg/m^3", description="fluid density"),
    "nu": Key(1e-06, lo=0.0, hi=10.0, units="m^2/s", description="kinematic viscosity"),
    "gx": Key(0.0, lo=-100.0, hi=100.0, units="m/s^2", description="gravity, x component"),
    "gy": Key(0.0, lo=-100.0, hi=100.0, units="m/s^2", description=
        "gravity, y component (3D only: y is the horizontal axis across the tank)"),
    "gz": Key(-9.81, lo=-100.0, hi=100.0, units="m/s^2", description=
        "gravity, z component (z is the vertical, the last axis in 2D and 3D)"),
    "beta": Key(0.97, lo=0.0, hi=1.0, units="-", description=
        "free-surface threshold: n* < beta n0 (BP, IP1) or N < beta N0 (IP2)"),
    "relax": Key(1.0, lo=0.0, hi=2.0, units="-", description=
        "BP source relaxation gamma_r (1 = Koshizuka & Oka 1996)"),
    "alpha": Key(4.5e-10, lo=0.0, hi=1e-05, units="1/Pa", description=
        "Ikeda compressibility alpha (PPE diagonal + alpha/dt^2)"),
    "surface_spread": Key(0.0, lo=0.0, hi=1.0, units="-", description=
        "neighbour-centroid check of the surface flag: a flagged particle stays surface only if |sum w r_ij| / sum w "
        "> surface_spread l0 (Khayyer et al. 2009 use 0.2; 0 = off, the study)"),
    "surface_scan": Key(0.0, lo=0.0, hi=4.0, units="-", description=
        "cone scan of the centroid-checked surface flag: a flagged particle with a neighbour within surface_scan l0 "
        "inside the 45-degree cone about its outward normal is interior (0 = off; <= re_pnd; needs surface_spread > "
        "0)"),
    "collision_ratio": Key(0.5, lo=0.0, hi=1.0, units="-", description="collision distance r_c / l0"),
    "restitution": Key(0.2, lo=0.0, hi=1.0, units="-", description="collision coefficient of restitution"),
    "a0": Key(0.096, lo=0.0, hi=2.0, units="-", description="IP1 coefficient of the 0th-order (n^k - n0) term"),
    "a1": Key(0.96, lo=0.0, hi=2.0, units="-", description="IP1 coefficient of the 1st-order (n^k - n^{k-1}) term"),
    "a2": Key(0.96, lo=0.0, hi=2.0, units="-", description=
        "IP1 coefficient of the 2nd-order (n* - 2n^k + n^{k-1}) term"),
    "p_hat_weight": Key(1.0, lo=0.0, hi=1.0, units="-", description=
        "weight theta of the neighbourhood minimum in the pressure gradient, p_j - [p_i - theta (p_i - p_hat_i)]: 1 = "
        "Koshizuka et al. 1998 (every pair repels; damps gravity waves), 0 = the plain p_j - p_i"),
    "grad_correction": Key(0.0, lo=0.0, hi=1.0, units="-", description=
        "blend kappa of the corrective-matrix pressure gradient C_i^-1 <grad p>_i, C_i = d/n0 sum w r r^T / r^2 "
        "(exact for linear p on any neighbourhood, e.g. the truncated one at the free surface; 0 = off, the study)"),
    "div_correction": Key(0.0, lo=0.0, hi=1.0, units="-", description=
        "blend of the corrective-matrix velocity divergence tr(C_i^-1 <grad u>_i) in a divergence-based source "
        "(IP2, qmps): exact for linear velocity fields on any neighbourhood, a squeezed lattice under a wave crest "
        "included (0 = off, the study)"),
    "p_art": Key(100.0, lo=0.0, hi=100000.0, units="Pa", description="IP1 artificial pressure"),
    "p_art_cutoff": Key(0.7, lo=0.0, hi=1.0, units="-", description=
        "IP1 artificial pressure off where n < p_art_cutoff n0"),
    "shift": Key(0.0, lo=0.0, hi=1.0, units="-", description=
        "particle-shifting strength A: inner fluid particles move by -A l0^2 grad C per step, velocity corrected "
        "(jaxmps.shifting; 0 = off, the study)"),
    "velocity_filter": Key(0.0, lo=0.0, hi=1.0, units="-", description=
        "fraction per step of the particle-scale velocity residual removed (jaxmps.numerics.filtering: zero for "
        "linear velocity fields; 0 = off, the study)"),
    "gamma": Key(0.01, lo=0.0, hi=1.0, units="-", description="IP2 weight of the PND term"),
    "c": Key(1.001, lo=1.0, hi=2.0, units="-", description="IP2 quasi-compressibility: PPE diagonal multiplier"),
    "df_weight": Key(1.0, lo=0.0, hi=2.0, units="-", description=
        "IP2 weight of the divergence-free term (1: Tanaka & Masunaga; 1 - gamma: polymps)"),
    # wave-maker laws (jaxmps.motion.paddles); cases with a paddle set them from their own keys
    "paddle_H": Key(0.05, lo=0.0, hi=10.0, units="m", description="goring paddle: target solitary-wave height H"),
    "paddle_h": Key(0.2, lo=1e-06, hi=100.0, units="m", description="goring paddle: still-water depth h"),
    "paddle_A": Key(0.2309, lo=-100.0, hi=100.0, units="m", description="stroke/linear/cycloid paddle: stroke A"),
    "paddle_t0": Key(1.158, lo=1e-06, hi=10000.0, units="s", description=
        "stroke/linear/cycloid paddle: stroke duration t0"),
    # elastic structure (jaxmps.solid.elastic); E > 0 and nu < 0.5 are required (nu = 0.5 is incompressible)
    "E": Key(1000000.0, lo=1e-06, hi=10000000000000.0, units="Pa", description=
        "structure Young's modulus (the study: 1e6)"),
    "poisson": Key(0.3, lo=-0.99, hi=0.4999, units="-", description="structure Poisson ratio nu (< 0.5)"),
    "rho_s": Key(1000.0, lo=1.0, hi=100000.0, units="kg/m^3", description="structure density"),
    "solid_art": Key(1.0, lo=0.0, hi=100.0, units="-", description="zero-energy-mode coefficient E_a / E (Kondo: 1)"),
}


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Params:
    """Traced physical and model coefficients (SI units, 0-d arrays). See ``PARAM_SPECS``."""

    dt: jax.Array
    rho: jax.Array
    nu: jax.Array
    gx: jax.Array
    gy: jax.Array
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
    div_correction: jax.Array
    a0: jax.Array
    a1: jax.Array
    a2: jax.Array
    p_art: jax.Array
    p_art_cutoff: jax.Array
    shift: jax.Array
    velocity_filter: jax.Array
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

    def gravity(self, dim: int) -> jax.Array:
        """(dim,) gravity vector, m/s^2: (gx, gz) in 2D, (gx, gy, gz) in 3D."""
        return jnp.stack([self.gx, self.gz] if dim == 2 else [self.gx, self.gy, self.gz])

    def to_dict(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name)) for f in dataclasses.fields(self)}


PARAM_NAMES = tuple(f.name for f in dataclasses.fields(Params))
assert set(PARAM_NAMES) == set(PARAM_SPECS)


def make_params(dtype=None, **values: float) -> Params:
    """Build ``Params`` from defaults overridden by ``values`` (unvalidated; see validation)."""
    dtype = dtype or jnp.result_type(float)
    merged = {k: spec.default for k, spec in PARAM_SPECS.items()}
    merged.update(values)
    return Params(**{k: jnp.asarray(merged[k], dtype=dtype) for k in PARAM_NAMES})
