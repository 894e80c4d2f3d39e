"""The validations jaxmps runs, by name, and the runner that measures them at a tier.

A :class:`Validation` is a name, a description and a ``measure(tier, out) -> Result`` function
that builds its cases, runs them, computes its :class:`~jaxmps.validation.report.Quantity` list
and writes its figure into the folder ``out``. The topic modules register theirs on import.
"""
from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

from jaxmps.core.validation import ConfigError
from jaxmps.validation.report import Result, Tier


@dataclasses.dataclass(frozen=True)
class Validation:
    """One validation: ``measure(tier, out)`` returns its :class:`Result`; ``tiers`` are those
    it runs at (a measurement too costly for CI runs at ``full`` only)."""

    name: str
    description: str
    measure: Callable[[Tier, str], Result]
    tiers: tuple[Tier, ...] = (Tier.CI, Tier.FULL)


VALIDATIONS: dict[str, Validation] = {}


def register(*validations: Validation) -> None:
    """Add validations to :data:`VALIDATIONS` (a name may be registered once)."""
    for v in validations:
        if v.name in VALIDATIONS:
            raise ValueError(f"validation {v.name!r} is registered twice")
        VALIDATIONS[v.name] = v


def selected(tier: Tier, only: str | None = None) -> list[Validation]:
    """The validations of ``tier``, or those named in ``only`` (comma-separated).

    Raises:
      ConfigError: a name that is no validation, or one that does not run at ``tier``.
    """
    if not only:
        return [v for v in VALIDATIONS.values() if tier in v.tiers]
    out = []
    for name in (n.strip() for n in only.split(",") if n.strip()):
        if name not in VALIDATIONS:
            raise ConfigError(f"unknown validation {name!r}; valid: {', '.join(VALIDATIONS)}")
        v = VALIDATIONS[name]
        if tier not in v.tiers:
            raise ConfigError(f"validation {name!r} runs at tier {', '.join(map(str, v.tiers))} only, "
                              f"not {tier}; use --tier {v.tiers[0]}")
        out.append(v)
    return out


def run_validations(tier: Tier, only: str | None = None, out: str = "validation",
                    log: Callable[[str], None] | None = None,
                    done: Callable[[list[Result]], None] | None = None) -> list[Result]:
    """Measure the :func:`selected` validations at ``tier``, figures into ``out``; each result
    carries its wall time. A validation that raises gives a result with ``failed`` set and the
    error in its notes, and the others still run. ``log`` gets one line as each starts and ends;
    ``done`` the results so far after each (to write the report as it grows)."""
    results = []
    for v in selected(Tier(tier), only):
        if log:
            log(f"validate {v.name} ({tier}) ...")
        t0 = time.perf_counter()
        try:
            r = v.measure(Tier(tier), out)
        except Exception as e:  # reported, not raised: one broken validation must not hide the rest
            r = Result(v.name, v.description, Tier(tier), {}, [], failed=True,
                       notes=f"FAILED: {type(e).__name__}: {e}")
        r.wall_s = time.perf_counter() - t0
        results.append(r)
        if done:
            done(results)
        if log:
            missed = [q.name for q in r.quantities if q.verdict == "missed"]
            log(f"  {v.name}: {len(r.quantities)} quantities in {r.wall_s:.0f} s"
                + (f"; targets missed: {', '.join(missed)}" if missed else "")
                + (f"; {r.notes}" if r.failed else ""))
    return results
