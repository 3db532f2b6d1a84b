"""Wave speeds for the crack read-outs."""

import numpy as np


def rayleigh_speed(c_p: float, c_s: float) -> float:
    """Root of (2 - xi^2)^2 = 4 sqrt(1 - xi^2 c_s^2/c_p^2) sqrt(1 - xi^2), times c_s (m/s)."""
    k = (c_s / c_p) ** 2

    def f(xi):
        return (2 - xi**2) ** 2 - 4 * np.sqrt(1 - k * xi**2) * np.sqrt(1 - xi**2)

    lo, hi = 0.5, 1.0 - 1e-12
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(lo) * f(mid) > 0 else (lo, mid)
    return 0.5 * (lo + hi) * c_s
