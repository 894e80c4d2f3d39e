"""Published reference data shipped with jaxmps, loadable by name after ``pip install``.

Every CSV opens with ``#`` lines naming the paper or benchmark, where the numbers were read and
the axes, then one header line (see ``README.md`` in this folder). The numbers are published
measurements or published computations; they are copied unchanged with their attribution.

    >>> from jaxmps import data
    >>> data.names()[:2]
    ['buchner_2002_pressure_p1_trixi', 'buchner_2002_pressure_p2_trixi']
    >>> header, values = data.load("lobovsky_2014_h300_p1")   # ['t_star', 'p_star'], (n, 2)
"""
from __future__ import annotations

import os

import numpy as np

_ROOT = os.path.dirname(os.path.abspath(__file__))


def names() -> list[str]:
    """Every dataset's name: the CSV's path below this folder without ``.csv`` (e.g.
    ``runup/synolakis1987_lab_runup_plane_beach_1to19.85``), sorted."""
    out = []
    for folder, _, files in os.walk(_ROOT):
        rel = os.path.relpath(folder, _ROOT)
        out += [os.path.normpath(os.path.join(rel, f[:-4])).replace(os.sep, "/")
                for f in files if f.endswith(".csv")]
    return sorted(out)


def path(name: str) -> str:
    """Absolute path of the dataset ``name`` (with or without ``.csv``).

    Raises:
      KeyError: no such dataset (the message lists the valid names)."""
    stem = name[:-4] if name.endswith(".csv") else name
    p = os.path.join(_ROOT, *stem.split("/")) + ".csv"
    if not os.path.isfile(p):
        raise KeyError(f"no bundled dataset {name!r}; valid: {', '.join(names())}")
    return p


def provenance(name: str) -> list[str]:
    """The ``#`` header lines of dataset ``name`` (paper, source, axes), without the ``#``."""
    with open(path(name)) as f:
        return [line[1:].strip() for line in f if line.startswith("#")]


def load(name: str) -> tuple[list[str], np.ndarray]:
    """(column names, (n, k) float array) of dataset ``name``; ``#`` lines skipped."""
    with open(path(name)) as f:
        lines = [line for line in f if line.strip() and not line.startswith("#")]
    header = [h.strip() for h in lines[0].split(",")]
    return header, np.loadtxt(lines[1:], delimiter=",", ndmin=2)


def rows(name: str) -> tuple[list[str], list[dict[str, str]]]:
    """(column names, one dict per row of strings) of dataset ``name``, for tables with text
    columns (:func:`load` reads numeric ones); ``#`` lines skipped."""
    with open(path(name)) as f:
        lines = [line.strip() for line in f if line.strip() and not line.startswith("#")]
    header = [h.strip() for h in lines[0].split(",")]
    return header, [dict(zip(header, (v.strip() for v in line.split(",")))) for line in lines[1:]]
