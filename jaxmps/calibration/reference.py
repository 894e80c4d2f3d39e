"""Reference signals: a :class:`Trace` read from a CSV (by path or by the name of a bundled
dataset of :mod:`jaxmps.data`) or from a probe of a run file, and its onset time."""
from __future__ import annotations

import dataclasses
import math
import os

import numpy as np

from jaxmps import data as bundled
from jaxmps.calibration.errors import CalibrationError


@dataclasses.dataclass(frozen=True)
class Trace:
    """A signal against time.

    Attributes:
      time: (T,) s, increasing.
      value: (T,) in ``units``.
      name: what it is (file and column, or run file and probe).
      units: e.g. ``"Pa"``.
    """

    time: np.ndarray
    value: np.ndarray
    name: str = ""
    units: str = "Pa"


def _read_csv(path: str) -> tuple[list[str], np.ndarray]:
    try:
        with open(path) as f:
            lines = [ln.strip() for ln in f if ln.strip() and not ln.lstrip().startswith("#")]
    except (OSError, UnicodeDecodeError) as e:
        raise CalibrationError(f"cannot read the reference {path!r}: {e}") from None
    if len(lines) < 3:
        raise CalibrationError(f"{path!r}: fewer than two data rows after the header")
    header = [h.strip() for h in lines[0].split(",")]
    try:
        data = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
    except ValueError as e:
        raise CalibrationError(f"{path!r}: not a numeric CSV after the header ({e})") from None
    return header, data


def load_reference(source: str, *, H: float | None = None, rho: float = 1000.0,
                   g: float = 9.81) -> Trace:
    """Read a reference trace.

    Args:
      source: ``file.csv`` with columns ``t_star, p_star`` (t* = t sqrt(g/H), p* = p/(rho g H);
        the bundled datasets of :mod:`jaxmps.data`, which may be named instead of a path, e.g.
        ``lobovsky_2014_h300_p1``) or ``t, p`` in s and Pa; or ``run.h5:probe`` for a probe of a
        jaxmps run file.
      H: column height, m; required for non-dimensional CSVs.
      rho, g: density (kg/m^3) and gravity (m/s^2) of the non-dimensionalisation.

    Returns:
      the trace in s and Pa, sorted by time (digitised curves are slightly out of order) with
      duplicate times averaged.

    Raises:
      CalibrationError: missing file, unknown columns, or H missing for a t*/p* file.
    """
    path, _, probe = source.partition(":") if not os.path.exists(source) else (source, "", "")
    if not os.path.exists(path) and not probe:
        try:
            path = bundled.path(path)
        except KeyError:
            pass
    if not os.path.exists(path):
        raise CalibrationError(f"reference {path!r} does not exist")
    if path.endswith((".h5", ".hdf5")):
        from jaxmps.run.io import RunFileError, load

        try:
            run = load(path)
        except RunFileError as e:
            raise CalibrationError(str(e)) from None
        if probe not in run.probes:
            raise CalibrationError(f"{path!r} has no probe {probe!r}; probes: "
                                   f"{', '.join(run.probes)} (write FILE.h5:PROBE)")
        t, v = run.probes[probe]
        return Trace(np.asarray(t, float), np.asarray(v, float), f"{path}:{probe}",
                     run.probe_info.get(probe, {}).get("units", "Pa"))
    if probe:
        raise CalibrationError(f"{source!r}: FILE:PROBE is for run files (.h5); a CSV holds one trace")
    header, data = _read_csv(path)
    cols = [h.lower() for h in header]
    if cols[:2] == ["t_star", "p_star"]:
        if H is None:
            raise CalibrationError(f"{path!r} is non-dimensional (t_star, p_star): give the "
                                   f"column height H (m), e.g. --H 0.3 for Lobovsky H = 300 mm")
        t, v = data[:, 0] / math.sqrt(g / H), data[:, 1] * rho * g * H
    elif cols[:2] in (["t", "p"], ["time", "pressure"], ["t_s", "p_pa"]):
        t, v = data[:, 0], data[:, 1]
    else:
        raise CalibrationError(f"{path!r}: columns {header[:2]} not understood; expected "
                               f"'t_star,p_star' or 't,p' (s, Pa)")
    order = np.argsort(t, kind="stable")
    t, v = t[order], v[order]
    tu, inv = np.unique(t, return_inverse=True)
    vu = np.bincount(inv, weights=v) / np.bincount(inv)
    return Trace(tu, vu, os.path.basename(path))




def onset_time(t: np.ndarray, v: np.ndarray, threshold: float) -> float:
    """First time the signal reaches ``threshold`` (linear interpolation), s; nan if never."""
    above = np.nonzero(v >= threshold)[0]
    if len(above) == 0:
        return float("nan")
    i = above[0]
    if i == 0:
        return float(t[0])
    f = (threshold - v[i - 1]) / (v[i] - v[i - 1])
    return float(t[i - 1] + f * (t[i] - t[i - 1]))


