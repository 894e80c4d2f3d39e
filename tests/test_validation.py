"""The validation runner: the report's arithmetic and regression check, and the ``ci`` tier of
every validation against the recorded baseline (the regression check of CI)."""
import json
import math
import os

import pytest

from jaxmps import validation
from jaxmps.cli import main
from jaxmps.validation.report import Quantity, Result, Tier, Verdict, baseline_of, markdown, regressions

BASELINE = os.path.join(os.path.dirname(__file__), "data", "validation_ci_baseline.json")


def _result(value):
    return Result("v", "a validation", Tier.CI, {"dx": 0.04}, [
        Quantity("rel", value, 2.0, target=0.1, tolerance=0.05),
        Quantity("abs", value - 2.0, 0.0, units="m", relative=False, target=0.05),
        Quantity("info", 3.0, None)])


def test_quantities_report_their_error_and_verdict_and_regressions_are_caught(tmp_path):
    r = _result(2.1)
    rel, ab, info = r.quantities
    assert rel.error == pytest.approx(0.05) and rel.verdict == Verdict.MET
    assert ab.error == pytest.approx(0.1) and ab.verdict == Verdict.MISSED
    assert info.error is None and info.verdict == Verdict.REPORTED
    base = baseline_of([r])
    assert list(base) == ["v/rel"]
    assert regressions([_result(2.14)], base) == []
    assert len(regressions([_result(2.2)], base)) == 1
    assert len(regressions([_result(math.nan)], base)) == 1
    gone = _result(2.1)
    gone.quantities = gone.quantities[1:]
    assert regressions([gone], base) == ["v/rel: in the baseline but not measured"]
    md = markdown([r])
    from jaxmps.validation import report
    path = report.write([r], str(tmp_path))[1]
    back = report.read(path)
    assert back[0].quantities == r.quantities and markdown(back) == md
    assert "| v | rel | 2.1 | 2 | +5.0 % | ±10 % | met |" in md
    assert "| v | abs | 0.1 m | 0 m | 0.1 m | ±0.05 m | missed |" in md


def test_bad_validation_input_exits_2(capsys):
    assert main(["validate", "--only", "nosuch"]) == 2
    assert "unknown validation 'nosuch'" in capsys.readouterr().err
    assert main(["validate", "--only", "csm3"]) == 2  # full tier only
    assert "--tier full" in capsys.readouterr().err


def test_every_validation_is_listed_with_its_tiers(capsys):
    assert main(["validate", "--list"]) == 0
    out = capsys.readouterr().out
    for name in ("dam_break_front", "lobovsky_h300", "buchner_2002", "solitary_wave", "standing_wave",
                 "cantilever", "csm3", "reef_fsi", "bp4_breaking", "bp4_runup_curve", "bp5_caseA",
                 "bp5_caseB", "bp5_caseC"):
        assert name in out and name in validation.VALIDATIONS


def test_the_ci_tier_reproduces_its_baseline(tmp_path, capsys):
    """Every ci-tier validation runs (none fails) and every quantity with a tolerance is within
    it of the recorded baseline (``jaxmps validate --tier ci --write-baseline`` records it)."""
    out = tmp_path / "report"
    rc = main(["validate", "--tier", "ci", "--out", str(out), "--baseline", BASELINE])
    text = capsys.readouterr().out
    assert "REGRESSION" not in text and "FAILED" not in text, text
    assert rc == 0, text
    results = json.loads((out / "results.json").read_text())
    assert {r["name"] for r in results} == {v.name for v in validation.selected(Tier.CI)}
    assert all(os.path.isfile(out / r["figure"]) for r in results)
    assert (out / "report.md").read_text().startswith("# Validation report")
