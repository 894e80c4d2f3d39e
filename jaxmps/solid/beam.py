"""Beam and plate theory the elastic body is checked against: Euler-Bernoulli cantilever under
its own weight (with a Timoshenko shear factor), the oscillating plate of Gray, Monaghan & Swift
(2001), and the first cantilever mode shape. SI units, per unit width (2-D plane strain/stress).
"""
from __future__ import annotations

import math

import numpy as np

from jaxmps.core.constants import G


def flexural_modulus(E: float, poisson: float, plane: str) -> float:
    """E' = E (plane stress) or E / (1 - nu^2) (plane strain), Pa."""
    return E if plane == "stress" else E / (1.0 - poisson**2)


def cantilever_theory(length, thickness, E, poisson, rho_s, plane="strain", g=G) -> dict:
    """Euler-Bernoulli cantilever per unit width: static tip deflection under its own weight
    q L^4 / (8 E' I) (m, downward positive) and first frequency (1.875^2 / (2 pi L^2))
    sqrt(E' I / (rho_s A)) (Hz); plus the Timoshenko shear correction factor of the deflection
    1 + 4 E' I / (kappa G A L^2) (kappa = 5/6), for reading a short, thick beam's result."""
    Ep = flexural_modulus(E, poisson, plane)
    I, A = thickness**3 / 12.0, thickness
    q = rho_s * g * A
    mu = E / (2 * (1 + poisson))
    return {"deflection": q * length**4 / (8 * Ep * I),
            "frequency": 1.875**2 / (2 * math.pi * length**2) * math.sqrt(Ep * I / (rho_s * A)),
            "timoshenko_factor": 1.0 + 4 * Ep * I / (5.0 / 6.0 * mu * A * length**2)}


def plate_theory(length, thickness, E, poisson, rho_s, V_f) -> dict:
    """Oscillating plate (Gray, Monaghan & Swift 2001, docs/method.md): kL = 1.875,
    omega^2 = E H^2 k^4 / (12 rho (1 - nu^2)); c0 = sqrt(K / rho), K = E / (3 (1 - 2 nu));
    the tip amplitude ~ V_f c0 / omega."""
    k = 1.875 / length
    omega = math.sqrt(E * thickness**2 * k**4 / (12 * rho_s * (1 - poisson**2)))
    c0 = math.sqrt(E / (3 * (1 - 2 * poisson)) / rho_s)
    return {"omega": omega, "period": 2 * math.pi / omega, "c0": c0,
            "amplitude": V_f * c0 / omega, "k": k}


def plate_mode(x, length):
    """First cantilever mode shape f(x) / f(L) (x from the clamp, m)."""
    kL = 1.875
    k = kL / length
    M = math.sin(kL) + math.sinh(kL)
    N = math.cos(kL) + math.cosh(kL)
    f = M * (np.cos(k * x) - np.cosh(k * x)) - N * (np.sin(k * x) - np.sinh(k * x))
    fL = 2 * (math.cos(kL) * math.sinh(kL) - math.sin(kL) * math.cosh(kL))
    return f / fL
