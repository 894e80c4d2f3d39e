"""Geometry of walls and fluid blocks on the square particle lattice.

Particles sit on lattice nodes i * l0. A tank of inner width W has its first wall layer on the
lines x = 0, x = W and z = 0; fluid fills nodes strictly inside, so the fluid's physical edge
(half a spacing from its outermost nodes) coincides with the wall's half-spacing face: a column
of n nodes is n * l0 wide. Wall layers carry a solved pressure; dummy layers behind them only
complete the number density. Wall plus dummy thickness must reach the largest operator radius
(``method.md`` §2.3).
"""
from __future__ import annotations

import math

import numpy as np

from .state import Kind


def layer_counts(r_max_over_l0: float, n_wall: int = 2) -> tuple[int, int]:
    """(wall, dummy) layer counts so that the total thickness covers r_max."""
    total = max(n_wall + 1, int(math.ceil(r_max_over_l0 - 1e-9)))
    return n_wall, total - n_wall


#: Largest number of lattice nodes along one axis (guards against a mistyped dx creating
#: billions of particles before anything else can complain).
MAX_NODES_PER_AXIS = 20_000


def nodes(length: float, l0: float) -> int:
    """Number of lattice spacings in ``length`` (m).

    Raises:
      ConfigError: more than ``MAX_NODES_PER_AXIS`` spacings (dx far too small for the geometry).
    """
    n = length / l0
    if n > MAX_NODES_PER_AXIS:
        from .validation import ConfigError
        raise ConfigError(f"dx={l0:g} m is too small for a {length:g} m geometry "
                          f"({n:.3g} spacings along one axis, at most {MAX_NODES_PER_AXIS})")
    return int(round(n))


def fluid_block(x0: float, z0: float, width: float, height: float, l0: float) -> np.ndarray:
    """(n, 2) nodes of a rectangular fluid block whose lower-left physical corner is (x0, z0)
    on a wall face line; the first node is one spacing in from it."""
    nx, nz = nodes(width, l0), nodes(height, l0)
    i, j = np.meshgrid(np.arange(1, nx + 1), np.arange(1, nz + 1), indexing="ij")
    return np.stack([x0 + i.ravel() * l0, z0 + j.ravel() * l0], axis=1)


def open_tank(width: float, height: float, l0: float, n_wall: int,
              n_dummy: int) -> tuple[np.ndarray, np.ndarray]:
    """Floor and two side walls of an open-topped tank with inner corners (0, 0) and (W, 0).

    Returns:
      (positions (n, 2) m, kinds (n,) int8): layer k = 0 .. n_wall-1 is WALL, the rest DUMMY.
    """
    nx, nz = nodes(width, l0), nodes(height, l0)
    layers = n_wall + n_dummy
    pos = []
    for k in range(layers):
        xs = np.arange(-(layers - 1), nx + layers) * l0  # floor row k spans the side walls
        pos.append(np.stack([xs, np.full_like(xs, -k * l0)], 1))
        zs = np.arange(1, nz + 1) * l0
        for x in (-k * l0, (nx + k) * l0):
            pos.append(np.stack([np.full_like(zs, x), zs], 1))
    # kind by the number of layers behind the nearest inner face (consistent in the corners)
    p = np.concatenate(pos)
    ix = np.rint(p[:, 0] / l0).astype(int)
    iz = np.rint(p[:, 1] / l0).astype(int)
    depth = np.maximum.reduce([-ix, ix - nx, -iz])  # layers behind the inner faces
    kinds = np.where(depth < n_wall, Kind.WALL, Kind.DUMMY).astype(np.int8)
    return p, kinds
