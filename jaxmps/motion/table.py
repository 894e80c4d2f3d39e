"""A paddle driven by a measured displacement record: the ``table`` paddle law.

Laboratory wave flumes are driven, and best reproduced, by the paddle's own measured trajectory
(its feedback signal) rather than by a theoretical law: the composite-beach benchmark of
Briggs et al. (1995) publishes one for each of its cases. The record is sampled (20 Hz there)
and quantised (0.1 mm), while the pressure solve feels the paddle's acceleration, so the law
interpolates the samples by a **clamped cubic spline**: C2 (position, velocity and acceleration
continuous, the acceleration piecewise linear between samples), zero velocity at both ends of
the record, and the paddle at rest at its first (last) sample before (after) the record. The
velocity is the spline's exact derivative, so position and velocity are consistent to round-off.

The spline is built on the host (:func:`spline_table`) and stored as tuples in the hashable law
object (a static argument, like every paddle law); evaluation inside the compiled step is a
``searchsorted`` and a cubic.
"""
from __future__ import annotations

import csv
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from scipy.interpolate import CubicSpline

from jaxmps.core.validation import ConfigError
from jaxmps.motion.paddles import PaddleLaw, Theory

#: displacement units a record may be given in, and their size in metres
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}


@dataclasses.dataclass(frozen=True, eq=True)
class Table(PaddleLaw):
    """Paddle position from a clamped cubic spline through a measured record.

    Attributes:
      times: (n,) sample times on the simulation clock, s, increasing.
      coef: (4, n - 1) spline coefficients, row k multiplying (t - t_i)^(3 - k), position in m.
    """

    times: tuple[float, ...]
    coef: tuple[tuple[float, ...], ...]

    name = "table"
    description = "measured paddle displacement x(t) from a CSV record, clamped cubic spline"
    reads = ()
    theory = Theory.BOUSSINESQ

    def _piece(self, t):
        tk = jnp.asarray(self.times, jnp.result_type(t, float))
        c = jnp.asarray(self.coef, tk.dtype)
        tc = jnp.clip(t, tk[0], tk[-1])
        i = jnp.clip(jnp.searchsorted(tk, tc, side="right") - 1, 0, tk.shape[0] - 2)
        return c[:, i], tc - tk[i], (t >= tk[0]) & (t <= tk[-1])

    def position(self, t, prm) -> jax.Array:
        c, s, _ = self._piece(t)
        return ((c[0] * s + c[1]) * s + c[2]) * s + c[3]

    def velocity(self, t, prm) -> jax.Array:
        c, s, inside = self._piece(t)
        return jnp.where(inside, (3.0 * c[0] * s + 2.0 * c[1]) * s + c[2], 0.0)

    def _played(self) -> np.ndarray:
        """Positions (m) at the knots from t = 0 on, after X(0) (the motion is X(t) - X(0))."""
        x = np.asarray(self.coef[3] + (self.end_position,))
        return x[np.asarray(self.times) > 0.0] - self.start_position

    @property
    def start_position(self) -> float:
        """X(0), m (the record evaluated at the run's start)."""
        return float(self.position(np.float64(0.0), None))

    @property
    def stroke(self) -> float:
        """Largest displacement from X(0) over the played record, m (host-side, for the flume
        checks)."""
        return float(np.max(np.abs(np.concatenate([[0.0], self._played()]))))

    @property
    def reach_back(self) -> float:
        """Largest displacement behind X(0), m (>= 0): room the flume needs behind the paddle."""
        return float(max(0.0, -np.min(np.concatenate([[0.0], self._played()]))))

    @property
    def end_position(self) -> float:
        """Position at the last sample, m."""
        c = np.asarray(self.coef)[:, -1]
        s = self.times[-1] - self.times[-2]
        return float(((c[0] * s + c[1]) * s + c[2]) * s + c[3])

    def peak_speed(self, samples: int = 20) -> float:
        """Largest |velocity| of the spline, m/s, sampled ``samples`` times per interval (host)."""
        c = np.asarray(self.coef)
        s = np.linspace(0.0, 1.0, samples)[:, None] * np.diff(self.times)[None, :]
        u = (3.0 * c[0] * s + 2.0 * c[1]) * s + c[2]
        return float(np.max(np.abs(u)))


def spline_table(t: np.ndarray, x: np.ndarray) -> Table:
    """The :class:`Table` law through samples ``x`` (m) at times ``t`` (s, simulation clock).

    Raises:
      ConfigError: fewer than 4 samples, times not strictly increasing, or a non-finite value.
    """
    t, x = np.asarray(t, float), np.asarray(x, float)
    if t.ndim != 1 or t.shape != x.shape or len(t) < 4:
        raise ConfigError(f"a paddle record needs at least 4 (time, displacement) samples; got {len(t)}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
        raise ConfigError("the paddle record holds a non-finite value (an empty or NaN cell?)")
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise ConfigError(f"the paddle record's times must increase: t[{k + 1}] = {t[k + 1]:g} s "
                          f"follows t[{k}] = {t[k]:g} s")
    sp = CubicSpline(t, x, bc_type="clamped")
    return Table(tuple(float(v) for v in t), tuple(tuple(float(v) for v in row) for row in sp.c))


def read_record(path: str, column: str | None, time_column: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(time s as written, values as written) of a CSV record with ``#`` comment lines and one
    header row: ``time_column`` (default: the first column) and ``column`` (default: the second).

    Raises:
      ConfigError: the file is missing or unreadable, or a column is not in its header.
    """
    try:
        with open(path, newline="") as f:
            rows = [r for r in csv.reader(line for line in f if line.strip() and not line.startswith("#"))]
    except OSError as e:
        raise ConfigError(f"paddle_file={path!r} cannot be read ({e.strerror}); give the path of a CSV "
                          f"with a time column and a displacement column") from None
    if len(rows) < 2:
        raise ConfigError(f"paddle_file={path!r} holds no data rows under its header")
    header = [h.strip() for h in rows[0]]
    tc = time_column or header[0]
    xc = column or (header[1] if len(header) > 1 else None)
    for name, what in ((tc, "time"), (xc, "displacement")):
        if name not in header:
            raise ConfigError(f"paddle_file={path!r} has no {what} column {name!r}; its columns: "
                              f"{', '.join(header)} (set paddle_column=...)")
    i, j = header.index(tc), header.index(xc)
    try:
        data = np.array([[float(r[i]), float(r[j])] for r in rows[1:]])
    except (ValueError, IndexError):
        raise ConfigError(f"paddle_file={path!r}: a row of columns {tc!r}, {xc!r} is not numeric") from None
    return data[:, 0], data[:, 1]


def load_table(path: str, column: str | None = None, time_offset: float | None = None,
               units: str = "m") -> Table:
    """The :class:`Table` law of a measured record: simulation time t = (record time) -
    ``time_offset`` (default: the first sample's time), displacement in ``units`` (m, cm or mm)
    converted to m."""
    if units not in UNITS:
        raise ConfigError(f"paddle_units={units!r} is not valid; choose one of: {', '.join(UNITS)}")
    t, x = read_record(path, column)
    t0 = float(t[0]) if time_offset is None else float(time_offset)
    if t[-1] - t0 <= 0:
        raise ConfigError(f"paddle_time_offset={t0:g} s lies after the record's last sample "
                          f"({t[-1]:g} s): nothing of the record would be played")
    law = spline_table(t - t0, x * UNITS[units])
    u0 = abs(float(law.velocity(np.float64(0.0), None)))
    if u0 > 1e-4:
        raise ConfigError(f"paddle_time_offset={t0:g} s starts the record while the paddle moves at "
                          f"{u0:.3g} m/s (the run starts from rest): use an offset at or before a "
                          f"sample where the paddle is at rest")
    return law
