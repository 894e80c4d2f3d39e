"""Validation against published measurements and analytic solutions, at two tiers (``ci``: the
regression check CI runs; ``full``: the committed report in ``docs/validation/``).

:mod:`.report` holds what is measured (:class:`Quantity`, :class:`Result`) and how it is written;
:mod:`.registry` the runner; the topic modules register their validations on import.
"""
from jaxmps.validation import flows, runup, structures  # noqa: F401  (they register their validations)
from jaxmps.validation.registry import VALIDATIONS, Validation, run_validations, selected
from jaxmps.validation.report import Quantity, Result, Tier, Verdict, regressions, write

__all__ = ["VALIDATIONS", "Quantity", "Result", "Tier", "Validation", "Verdict", "regressions",
           "run_validations", "selected", "write"]
