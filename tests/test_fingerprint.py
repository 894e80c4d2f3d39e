"""Regression fingerprint: six reference runs (BP, IP1 and IP2 dam break, the solitary-wave flume,
reef_fsi, the cantilever) to 40-60 steps in float64, against the arrays recorded before the
package was restructured (``tests/fingerprint.py``, which also checks the full 200-400-step runs).

On the machine that recorded them the runs are bitwise equal; the tolerance (1e-10 of each array's
largest magnitude) only admits a different CPU's floating-point summation order."""
import os

import numpy as np
import pytest
from fingerprint import CASES, compare, fingerprint

STORED = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "fingerprint_short.npz")


@pytest.fixture(scope="module")
def stored():
    return dict(np.load(STORED))


@pytest.mark.parametrize("key", list(CASES))
def test_the_reference_run_is_unchanged(key, stored):
    ref = {k.split(":", 1)[1]: v for k, v in stored.items() if k.startswith(key + ":")}
    assert ref, f"no stored fingerprint for {key}"
    bad = compare(ref, fingerprint(key, CASES[key][3]), rtol=1e-10)
    assert not bad, f"{key}: " + "; ".join(bad)
