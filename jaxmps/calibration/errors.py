"""The calibration's errors, both ``ValueError``s so that callers may catch either."""
from __future__ import annotations


class CalibrationError(ValueError):
    """A calibration that cannot start: bad reference, no overlap with the fit window."""


class RolloutFailed(CalibrationError):
    """The rollout at the start values fails numerically (its status bits are named)."""


class GradientOverflow(CalibrationError):
    """The estimated gradient is not finite: the sensitivity of a chaotic rollout has overflowed
    over the horizon (the message names it and the estimator that avoids it)."""
