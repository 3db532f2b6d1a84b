"""The interface of irreversible bond-degradation laws gamma (seed eqs. (dfs), (dfs2), k r_c).

A law owns the per-bond history it needs (None, max r, or a time integral) next to
the boolean `intact` mask held by the state. All thresholds are given as multiples
of the potential's inflection r_c, so a law does not change when the material is
recalibrated.
"""

import abc
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

from .._errors import SceneError


def smooth_cutoff(x):
    """h(x): 1 for x <= 0, 0 for x >= 1, C^2 quintic in between (decreasing)."""
    x = jnp.clip(x, 0.0, 1.0)
    return 1.0 - x**3 * (10.0 - 15.0 * x + 6.0 * x * x)


def check_ratio(name, value, lower, fix):
    try:  # tracer-safe: values traced under jit/vmap are checked where they were made
        value_f, lower_f = float(value), float(lower)
    except (TypeError, jax.errors.ConcretizationTypeError):
        return
    if not value_f > lower_f:
        raise SceneError(f"degradation.{name} = {value!r} must exceed {lower}; {fix}")


class AbstractDegradation(eqx.Module):
    """gamma(history) in [0, 1], non-increasing in time; gamma = 0 means broken."""

    def init_history(self, r: Float[Array, "..."]) -> Float[Array, "..."] | None:
        """History at t = 0 for the initial bond values r (None if the law keeps none)."""
        return None

    @abc.abstractmethod
    def update(
        self, intact: Bool[Array, "..."], history, r: Float[Array, "..."], r_c, dt
    ) -> tuple[Bool[Array, "..."], Float[Array, "..."] | None]:
        """New (intact, history) after the bonds reached r over a step dt."""

    def previous_history(self, intact, history, r: Float[Array, "..."], r_c, dt):
        """The history before `update` made (intact, history) from bond values r over dt:
        the reversible adjoint runs the steps backwards with it. Laws whose update forgets
        its input say why in `irreversible` instead (the default keeps no history)."""
        return history

    def quantized(self, quantum) -> "AbstractDegradation":
        """The law with its history kept on a grid of `quantum` (history units), so that
        `previous_history` undoes `update` exactly (the reversible adjoint's forward run);
        laws without a history are their own."""
        return self

    #: Why the law's update cannot be undone (None: it can; `previous_history`).
    irreversible: ClassVar[str | None] = None
    #: Forward mode gathers each bond's force tangent once (`bond_divergence`): worth
    #: it where gamma has a tangent and reverse mode has its own adjoint (the
    #: time-integrated law); the max-strain law's only reverse mode, the checkpointed one,
    #: lost 15-60% with it (measured), so it stays off there.
    tangent_once: ClassVar[bool] = False

    def gamma(self, intact: Bool[Array, "..."], history, r_c) -> Float[Array, "..."]:
        """Degradation factor; the default is 1 for intact and 0 for broken bonds."""
        return intact

    def break_energy(self, potential) -> Float[Array, ""]:
        """Energy (J/m^2, g's units) a bond takes with it when this law fails it.

        The default, C^+, holds for laws that reach gamma = 0 only once g is on its plateau.
        """
        return potential.C_plus

    def scaled(self, length, time) -> "AbstractDegradation":
        """The law in units where lengths are divided by `length` (m) and times by `time`
        (s); thresholds given in multiples of r_c need no change."""
        return self

    def history_unit(self, length, time):
        """What the history is divided by in those units (the default: r, m^(1/2))."""
        return length**0.5
