"""Search intervals: a bijection between unconstrained reals and an open interval, so that an
optimiser never steps a coefficient out of its valid range (``lo + (hi - lo) sigmoid(z)``)."""
from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from jaxmps.core.params import PARAM_SPECS, Params
from jaxmps.core.validation import ConfigError

#: Coefficients a calibration may fit, with default search intervals (narrower than the
#: validity ranges of ``PARAM_SPECS`` where the physics demands: c stays a small perturbation).
DEFAULT_BOUNDS: dict[str, tuple[float, float]] = {
    "a0": (0.0, 1.0), "a1": (0.0, 2.0), "a2": (0.0, 2.0), "gamma": (0.0, 0.2),
    "c": (1.0, 1.05), "relax": (0.0, 1.5), "nu": (0.0, 1e-4), "p_art": (0.0, 1000.0),
    "alpha": (0.0, 1e-7), "restitution": (0.0, 1.0),
}




@dataclasses.dataclass(frozen=True)
class Bounds:
    """Open interval (lo, hi) as the image of R: v = lo + (hi - lo) sigmoid(z)."""

    lo: float
    hi: float

    def __post_init__(self):
        if not self.hi > self.lo:
            raise ConfigError(f"bounds ({self.lo:g}, {self.hi:g}): need lo < hi")

    def forward(self, z):
        return self.lo + (self.hi - self.lo) * jax.nn.sigmoid(z)

    def derivative(self, z):
        """dv/dz at ``z``."""
        s = jax.nn.sigmoid(z)
        return (self.hi - self.lo) * s * (1.0 - s)

    def inverse(self, v):
        f = (np.asarray(v, float) - self.lo) / (self.hi - self.lo)
        if not 0.0 < f < 1.0:
            raise ConfigError(f"start value {float(v):g} is not inside the bounds "
                              f"({self.lo:g}, {self.hi:g})")
        return float(np.log(f) - np.log1p(-f))


def make_bounds(fit: Sequence[str], bounds: dict[str, tuple[float, float]] | None = None
                ) -> dict[str, Bounds]:
    """Bounds for each fitted name: ``bounds`` first, then ``DEFAULT_BOUNDS``, then the validity
    range of ``PARAM_SPECS``. Raises ConfigError for names that are not coefficients."""
    out = {}
    for name in fit:
        if name not in PARAM_SPECS or name == "dt":
            from jaxmps.core.validation import suggest

            raise ConfigError(f"cannot fit {name!r}{suggest(name, PARAM_SPECS)}: fit one of "
                              f"{', '.join(k for k in PARAM_SPECS if k != 'dt')}")
        lo, hi = (bounds or {}).get(name) or DEFAULT_BOUNDS.get(name) or (PARAM_SPECS[name].lo, PARAM_SPECS[name].hi)
        out[name] = Bounds(float(lo), float(hi))
    return out




def unconstrain(fit: Sequence[str], bounds: dict[str, Bounds], base: Params) -> dict[str, jax.Array]:
    """The unconstrained variables z (name -> 0-d array) of the coefficients ``fit`` of ``base``."""
    return {k: jnp.asarray(bounds[k].inverse(getattr(base, k)), base.dt.dtype) for k in fit}


def constrain(z: dict, fit: Sequence[str], bounds: dict[str, Bounds], base: Params) -> dict:
    """The coefficient values (name -> 0-d array, ``base``'s dtypes) of the variables ``z``."""
    return {k: bounds[k].forward(z[k]).astype(getattr(base, k).dtype) for k in fit}
