"""Validation of user input before anything is compiled or written.

Every configuration value a user can set is declared once as a :class:`Key` (type, range, units,
description). :func:`check` refuses unknown keys (with the valid list and a close-match
suggestion) and out-of-range values with a :class:`ConfigError` whose message names the value and
the valid range; the CLI turns it into exit code 2 without a traceback.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
from typing import Any


class ConfigError(ValueError):
    """Invalid user input: unknown name, bad value or impossible geometry."""


@dataclasses.dataclass(frozen=True)
class Key:
    """One settable configuration value.

    Attributes:
      default: value used when the user sets none.
      type: ``float``, ``int``, ``bool``, ``str`` or ``floats`` (a list of floats).
      lo, hi: inclusive range for numbers (each element for ``floats``).
      units, description: documentation shown by ``jaxmps cases --keys``.
      choices: allowed strings for ``str`` keys.
      open_lo: the lower bound itself is excluded (e.g. dx > 0).
    """

    default: Any
    type: str = "float"
    lo: float = -math.inf
    hi: float = math.inf
    units: str = "-"
    description: str = ""
    choices: tuple[str, ...] = ()
    open_lo: bool = False

    def parse(self, name: str, value: Any) -> Any:
        """Convert a string (from ``--set``) or Python value, and check its range."""
        try:
            if self.type == "floats":
                if isinstance(value, str):
                    value = [v for v in value.split(",") if v.strip()]
                if isinstance(value, (int, float)):
                    value = [value]
                out = tuple(float(v) for v in value)
                for v in out:
                    self._check_number(name, v)
                return out
            if self.type == "bool":
                if isinstance(value, str):
                    low = value.strip().lower()
                    if low not in ("1", "0", "true", "false", "yes", "no", "on", "off"):
                        raise ValueError
                    return low in ("1", "true", "yes", "on")
                return bool(value)
            if self.type == "str":
                value = str(value)
                if self.choices and value not in self.choices:
                    raise ConfigError(f"{name}={value!r} is not valid; choose one of: "
                                      f"{', '.join(self.choices)}")
                return value
            if self.type == "int":
                if isinstance(value, float) and not value.is_integer():
                    raise ValueError
                out = int(value)
            else:
                out = float(value)
        except ConfigError:
            raise
        except (TypeError, ValueError):
            raise ConfigError(f"{name}={value!r} is not a valid {self.type}"
                              f"{self._range_text()}") from None
        self._check_number(name, out)
        return out

    def _range_text(self) -> str:
        if self.type in ("str", "bool"):
            return ""
        lo = "(" if self.open_lo else "["
        return f" (valid range {lo}{self.lo:g}, {self.hi:g}] {self.units})"

    def _check_number(self, name: str, v: float) -> None:
        if not math.isfinite(v):
            raise ConfigError(f"{name}={v} is not a finite number{self._range_text()}")
        if v < self.lo or v > self.hi or (self.open_lo and v <= self.lo):
            raise ConfigError(f"{name}={v:g} is out of range{self._range_text()}")


def suggest(name: str, valid) -> str:
    close = difflib.get_close_matches(name, list(valid), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def check(overrides: dict[str, Any], keys: dict[str, Key], what: str) -> dict[str, Any]:
    """Merge ``overrides`` into the defaults of ``keys``, refusing unknown names and bad values.

    Returns the complete, parsed settings dictionary.
    """
    unknown = [k for k in overrides if k not in keys]
    if unknown:
        k = unknown[0]
        raise ConfigError(f"unknown key {k!r} for {what}{suggest(k, keys)}; valid keys: "
                          f"{', '.join(sorted(keys))}")
    out = {k: key.default for k, key in keys.items()}
    for k, v in overrides.items():
        out[k] = keys[k].parse(k, v)
    return out


#: phases compiled into the step only when the case is built with their traced leaf > 0:
#: (StaticConfig flag, Params leaf, what the phase is, an example value for the message)
COMPILED_PHASES = (("shifting", "shift", "particle shifting", "shift=0.2"),
                   ("velocity_filter", "velocity_filter", "the velocity filter", "velocity_filter=0.05"),
                   ("grad_correction", "grad_correction", "the corrected gradient",
                    "grad_correction=1"),
                   ("div_correction", "div_correction", "the corrected divergence",
                    "div_correction=1"))


def check_radii(re_pnd: float, re_grad: float, re_lap: float, re_hat: float = 0.0) -> None:
    """Host check of the kernel radii (units of l0): each must exceed 1 so that the nearest
    neighbours take part, and ``re_hat`` (0: re_grad itself) must lie in (1, re_grad], since p_hat
    is a minimum over the gradient's neighbours. Raises ConfigError naming the valid range."""
    for name, r in (("re_pnd", re_pnd), ("re_grad", re_grad), ("re_lap", re_lap)):
        if not r > 1.0:
            raise ConfigError(f"{name}={r:g} l0 must exceed 1: a kernel that ends inside the "
                              f"nearest-neighbour distance sees no neighbours on the lattice")
    if re_hat and not 1.0 < re_hat <= re_grad:
        raise ConfigError(f"re_hat={re_hat:g} l0 must lie in (1, re_grad = {re_grad:g}] "
                          "(the nearest neighbours must take part, and p_hat is a minimum over the "
                          "gradient's neighbours), or be 0 for re_grad itself")


def check_compiled(cfg, params=None, names=()) -> None:
    """Host check: a case built without one of :data:`COMPILED_PHASES` has no such phase, so its
    leaf > 0 in ``params`` (or the leaf among fitted ``names``) would be silently ignored.
    Raises ConfigError naming the fix. Also checks the kernel radii (:func:`check_radii`), which
    a :class:`~jaxmps.config.StaticConfig` built by hand has not been through."""
    import numpy as np

    check_radii(cfg.re_pnd, cfg.re_grad, cfg.re_lap, cfg.re_hat)

    for flag, leaf, what, example in COMPILED_PHASES:
        if getattr(cfg, flag):
            continue
        if leaf in names or (params is not None and np.any(np.asarray(getattr(params, leaf)) > 0)):
            raise ConfigError(f"{leaf} > 0 (or fitting {leaf}) on a case built without {what}: "
                              f"the phase is compiled in at build time; build the case with "
                              f"{leaf} > 0, e.g. make_case(..., {example}) or --set {example}")
