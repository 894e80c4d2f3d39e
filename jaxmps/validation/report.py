"""What a validation measures and how it is reported: quantities against references and targets,
the tiers, the regression check against a recorded baseline, and the report files.

A :class:`Quantity` is one measured number beside its reference (a laboratory value, an analytic
solution or a published computation, named in ``source``), the accuracy ``target`` the project
aims at, and the ``tolerance`` within which a rerun of the same tier must reproduce the recorded
baseline value (the regression check CI runs). Targets say how good the model is; tolerances say
whether a change made it worse.
"""
from __future__ import annotations

import dataclasses
import enum
import json
import math
import os
from typing import Any


class Tier(enum.StrEnum):
    """How much each validation computes: ``ci`` small and fast (minutes for all, the regression
    check), ``full`` the resolutions the documented results use (hours on a CPU)."""

    CI = "ci"
    FULL = "full"


class Verdict(enum.StrEnum):
    """A quantity against its target: ``met``, ``missed``, or ``reported`` (no target)."""

    MET = "met"
    MISSED = "missed"
    REPORTED = "reported"


@dataclasses.dataclass(frozen=True)
class Quantity:
    """One measured value against its reference.

    Attributes:
      name: short identifier, unique within its validation (``runup_R_over_d``).
      value: the model's value; reference: the reference value (None: no reference, e.g. an
        error measure whose ideal is 0 is given with reference 0 and ``relative=False``).
      units: units of value and reference ("-" for dimensionless).
      target: the accuracy aimed at: |error| <= target (None: reported only).
      relative: error = value / reference - 1 (True) or value - reference (False).
      tolerance: the regression band, |value - baseline| <= tolerance (units of value).
      source: where the reference comes from.
    """

    name: str
    value: float
    reference: float | None
    units: str = "-"
    target: float | None = None
    relative: bool = True
    tolerance: float | None = None
    source: str = ""

    @property
    def error(self) -> float | None:
        if self.reference is None or not math.isfinite(self.value):
            return None
        if self.relative:
            return self.value / self.reference - 1.0 if self.reference != 0 else None
        return self.value - self.reference

    @property
    def verdict(self) -> Verdict:
        if self.target is None or self.error is None:
            return Verdict.REPORTED
        return Verdict.MET if abs(self.error) <= self.target else Verdict.MISSED

    def as_dict(self) -> dict[str, Any]:
        return {**dataclasses.asdict(self), "error": self.error, "verdict": str(self.verdict)}


@dataclasses.dataclass
class Result:
    """One validation's outcome at one tier.

    Attributes:
      name, description: the validation's.
      tier: the tier it ran at; settings: the model and resolution it used (for the report).
      quantities: what it measured; figure: the PNG's file name in the output folder (or None).
      wall_s: its wall time, s; notes: anything the table cannot say (one line).
      failed: the validation raised (its error is in ``notes``).
    """

    name: str
    description: str
    tier: Tier
    settings: dict[str, Any]
    quantities: list[Quantity]
    figure: str | None = None
    wall_s: float = 0.0
    notes: str = ""
    failed: bool = False

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "description": self.description, "tier": str(self.tier),
                "settings": self.settings, "quantities": [q.as_dict() for q in self.quantities],
                "figure": self.figure, "wall_s": self.wall_s, "notes": self.notes, "failed": self.failed}


def _fmt(v, units="", digits: int = 3) -> str:
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return "nan"
    a = abs(v)
    s = f"{v:.{digits}g}" if (a >= 1e-3 and a < 1e4) or a == 0 else f"{v:.{digits}e}"
    return s + ("" if units in ("", "-") else f" {units}")


def _err(q: Quantity) -> str:
    e = q.error
    if e is None:
        return "-"
    return f"{100 * e:+.1f} %" if q.relative else _fmt(e, q.units)


def _target(q: Quantity) -> str:
    if q.target is None:
        return "-"
    return f"±{100 * q.target:g} %" if q.relative else f"±{_fmt(q.target, q.units)}"


def markdown(results: list[Result]) -> str:
    """The report: one table of every quantity, then a section per validation with its settings,
    wall time, notes and figure."""
    lines = ["# Validation report", "",
             f"Tier: {', '.join(sorted({str(r.tier) for r in results}))}. "
             "Error = value / reference - 1 (%) or value - reference; a target is |error| <= target.", "",
             "| validation | quantity | value | reference | error | target | verdict |",
             "|---|---|---|---|---|---|---|"]
    for r in results:
        if r.failed:
            lines.append(f"| {r.name} | (failed: see below) | - | - | - | - | - |")
        for q in r.quantities:
            # an absolute error on a large value (an arrival on the lab clock, 270 s): enough digits to see it
            dg = 5 if not q.relative and q.reference is not None and abs(q.reference) >= 100 else 3
            lines.append(f"| {r.name} | {q.name} | {_fmt(q.value, q.units, dg)} | {_fmt(q.reference, q.units, dg)} | "
                         f"{_err(q)} | {_target(q)} | {q.verdict} |")
    for r in results:
        lines += ["", f"## {r.name}", "", r.description, "",
                  "Settings: " + ", ".join(f"{k} = {v}" for k, v in r.settings.items())
                  + f". Wall time {r.wall_s:.0f} s.", ""]
        sources = sorted({q.source for q in r.quantities if q.source})
        if sources:
            lines += ["References: " + "; ".join(sources) + ".", ""]
        if r.notes:
            lines += [r.notes, ""]
        if r.figure:
            lines += [f"![{r.name}]({r.figure})", ""]
    return "\n".join(lines) + "\n"


def write(results: list[Result], out: str) -> tuple[str, str]:
    """Write ``report.md`` and ``results.json`` into ``out``; returns their paths."""
    os.makedirs(out, exist_ok=True)
    md, js = os.path.join(out, "report.md"), os.path.join(out, "results.json")
    with open(md, "w") as f:
        f.write(markdown(results))
    with open(js, "w") as f:
        json.dump([r.as_dict() for r in results], f, indent=1)
    return md, js


def baseline_of(results: list[Result]) -> dict[str, dict[str, float]]:
    """``{"validation/quantity": {"value", "tolerance"}}`` of the quantities that have a tolerance."""
    return {f"{r.name}/{q.name}": {"value": q.value, "tolerance": q.tolerance}
            for r in results for q in r.quantities if q.tolerance is not None}


def regressions(results: list[Result], baseline: dict[str, dict[str, float]]) -> list[str]:
    """One line per quantity farther from its baseline value than its tolerance, or not finite,
    and per baseline quantity of a validation that ran but did not measure it (a quantity that
    disappears is a regression too). Quantities missing from the baseline are not checked (a new
    validation records its own)."""
    out = []
    ran = {r.name: {q.name for q in r.quantities} for r in results}
    for key in sorted(baseline):
        name, quantity = key.split("/", 1)
        if name in ran and quantity not in ran[name]:
            out.append(f"{key}: in the baseline but not measured")
    for r in results:
        for q in r.quantities:
            b = baseline.get(f"{r.name}/{q.name}")
            if b is None or q.tolerance is None:
                continue
            if not math.isfinite(q.value) or abs(q.value - b["value"]) > q.tolerance:
                out.append(f"{r.name}/{q.name} = {_fmt(q.value, q.units)}: baseline {_fmt(b['value'], q.units)} "
                           f"± {_fmt(q.tolerance, q.units)}")
    return out


def case_settings(case, keys=("model", "dx", "grad_correction", "p_art", "re_grad")) -> dict[str, Any]:
    """The model, resolution and time step of a case, for the report."""
    out = {k: case.settings[k] for k in keys if k in case.settings}
    out["dt"] = float(f"{float(case.params.dt):.6g}")
    return out


def save_figure(fig, out: str, name: str, dpi: int = 80) -> str:
    """Save a matplotlib figure as ``out/name.png`` (small: the full tier's are committed),
    close it, and return the file name relative to ``out``."""
    import matplotlib.pyplot as plt

    os.makedirs(out, exist_ok=True)
    fname = f"{name}.png"
    fig.savefig(os.path.join(out, fname), dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return fname


def new_figure(rows: int = 1, cols: int = 1, size: tuple[float, float] = (7.0, 4.0)):
    """A (figure, axes) pair on the non-interactive Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(rows, cols, figsize=size, squeeze=False)


def read(path: str) -> list[Result]:
    """The results of a ``results.json`` written by :func:`write` (to merge reports of separate
    runs: ``write(read(a) + read(b), out)``)."""
    with open(path) as f:
        rows = json.load(f)
    fields = {f.name for f in dataclasses.fields(Quantity)}
    return [Result(r["name"], r["description"], Tier(r["tier"]), r["settings"],
                   [Quantity(**{k: v for k, v in q.items() if k in fields}) for q in r["quantities"]],
                   r["figure"], r["wall_s"], r["notes"], r.get("failed", False)) for r in rows]
