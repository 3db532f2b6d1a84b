"""The run-time checks of a run: finite start state, finite energies, energy balance."""

import jax
import numpy as np

from .._energies import energies
from .._errors import SimulationError
from .._jit import dispatch_jit
from .._state import State

# The energy check starts at this step. Velocity Verlet's discrete balance is off by
# O(dt^2) per step, which early in a run (a ramped load, K and W both near 0) is all of
# the energy scale: checking steps 1-2 gave a false "unstable" alarm. An unstable mode
# grows from rounding, so it cannot reach the tolerance this early unless dt is far above
# the limit, and then the non-finite check and the next energy check stop it.
ENERGY_CHECK_FROM = 20


def balance(e: dict):
    """(residual, energy scale K + E + D + |W_ext|) of an energies dict (JAX or NumPy)."""
    return e["residual"], e["kinetic"] + e["elastic"] + e["damage"] + abs(e["external_work"])


energy_check = dispatch_jit(light=True)(lambda sim, state: balance(energies(sim, state)))


def check_start_finite(state: State) -> None:
    """A NaN or inf already in the start state is the input's fault, not the time step's."""
    # NumPy on the host: an eager jnp check compiles a small program per field.
    bad = [
        name
        for name in ("u", "v", "a")
        if not np.isfinite(np.asarray(jax.device_get(getattr(state, name)))).all()
    ]
    if bad:
        raise SimulationError(
            f"the start state is not finite ({', '.join(bad)} hold NaN or inf) before any "
            "step; check [initial] (velocity, displacement_gradient) or the State passed in."
        )


def check_energies_finite(values: dict, step: int, dt: float) -> None:
    """Stop on an energy that is NaN or inf while the state is still finite (float32
    overflow of v^2 or u^2 under an enormous load)."""
    bad = {k: float(v) for k, v in values.items() if not np.isfinite(v)}
    if bad:
        listed = ", ".join(f"{k} = {v}" for k, v in bad.items())
        raise SimulationError(
            f"non-finite energy at step {step} (t = {step * dt:.6g} s): {listed}. The load or "
            "the initial fields are far too large for the precision (float32 overflows above "
            "3.4e38); check load.force and [initial], or use precision = 'float64'."
        )
