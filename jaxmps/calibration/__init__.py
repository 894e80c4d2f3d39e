"""Gradient calibration of model coefficients against reference pressure traces.

The pieces compose like optax transformations:

- :mod:`.reference`: a :class:`Trace` from a CSV (by path, or by the name of a bundled dataset of
  :mod:`jaxmps.data`; non-dimensional ``t_star, p_star`` columns made dimensional with the
  column height H) or from a probe of a run file;
- :mod:`.bounds`: :class:`Bounds`, a bijection between unconstrained reals and an open interval,
  so that an optimiser never steps a coefficient out of its valid range;
- :mod:`.loss`: :class:`TraceLoss`, the misfit of a probe against the reference on the rollout's
  time grid (moving-average smoothing, a fit window, point-wise or on a :class:`Feature`:
  arrival, first peak, impulse, plateau);
- :mod:`.estimators`: which gradient the fit follows: :class:`Exact` (through the whole
  rollout), :class:`Windowed` (multiple shooting) or :class:`Differences` (central differences of
  the ensemble-mean loss), each averaged over :class:`Realisations`;
- :mod:`.objective`: the ensemble-mean loss as one compiled function, :class:`Objective`;
- :mod:`.fit`: :func:`calibrate`, an optax loop with one compiled iteration, and
  :func:`loss_slices`; :mod:`.report`: the JSON and figures.

Gradients flow through the continuous parts of every step (sources, PPE coefficients, pressure
gradient, viscous and gravity terms); neighbour indices, surface flags and collision triggers
are discrete and carry none (``jax.lax.stop_gradient`` in the models). The PPE is differentiated
implicitly (adjoint solve with the same CG tolerance ``cg_tol``).
"""
from jaxmps.calibration.bounds import DEFAULT_BOUNDS, Bounds, constrain, make_bounds, unconstrain
from jaxmps.calibration.errors import CalibrationError, GradientOverflow, RolloutFailed
from jaxmps.calibration.estimators import (
    Combine,
    Differences,
    Estimator,
    Exact,
    Realisations,
    Windowed,
    default_estimator,
)
from jaxmps.calibration.fit import CalibrationResult, calibrate, loss_slices
from jaxmps.calibration.loss import Feature, TraceLoss, feature_of, misfit, roughness_of, value
from jaxmps.calibration.objective import Objective
from jaxmps.calibration.reference import Trace, load_reference, onset_time
from jaxmps.calibration.report import report

__all__ = [
    "Bounds", "CalibrationError", "CalibrationResult", "Combine", "DEFAULT_BOUNDS", "Differences", "Estimator",
    "Exact", "Feature",
    "GradientOverflow", "Objective", "Realisations", "RolloutFailed", "Trace", "TraceLoss", "Windowed",
    "calibrate", "constrain", "default_estimator", "feature_of", "load_reference", "loss_slices",
    "make_bounds", "misfit", "onset_time", "report", "roughness_of", "unconstrain", "value",
]
