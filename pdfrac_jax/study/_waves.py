"""Wave-speed and dispersion errors of a lattice, from its symbol (no run needed)."""

import math

import jax.numpy as jnp
import numpy as np

from .._lattice import Lattice
from .._stability import dispersion_matrix, long_wave_speeds


def _continuum_stand_in(lattice: Lattice, ratio: float = 40.0) -> Lattice:
    """The nonlocal continuum operator, evaluated by the same sum on a lattice of spacing
    eps / ratio (a quadrature of its integral over the horizon ball)."""
    eps = float(lattice.horizon)
    return Lattice.create(np.ones((3, 3), bool), eps / ratio, eps, dtype=lattice.spacing.dtype)


def wave_errors(model, lattice: Lattice, c_p: float, c_s: float) -> dict:
    """Relative errors of the lattice's long-wave P and S speeds against targets (m/s),
    and of its short-wave frequencies against the nonlocal continuum's (the same kernel
    integrated over the horizon), along x at wavelengths 4 eps and 2 eps."""
    p, s = (float(v) for v in long_wave_speeds(model, lattice))
    out = dict(c_p=p, c_s=s, c_p_error=p / c_p - 1, c_s_error=s / c_s - 1)
    fine = _continuum_stand_in(lattice)
    eps = float(lattice.horizon)
    for name, wavelength in (("4eps", 4 * eps), ("2eps", 2 * eps)):
        k = jnp.asarray([[2 * math.pi / wavelength, 0.0]], lattice.spacing.dtype)
        w_lat = np.sqrt(np.linalg.eigvalsh(np.asarray(dispersion_matrix(model, lattice, k)))[0])
        w_con = np.sqrt(np.linalg.eigvalsh(np.asarray(dispersion_matrix(model, fine, k)))[0])
        # eigenvalues ascending: S then P
        out[f"dispersion_{name}_s"] = float(w_lat[0] / w_con[0] - 1)
        out[f"dispersion_{name}_p"] = float(w_lat[1] / w_con[1] - 1)
    return out
