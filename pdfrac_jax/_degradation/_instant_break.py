"""Instant breaking at k r_c: the seed's simulations."""

import equinox as eqx

from ._base import AbstractDegradation, check_ratio


class InstantBreak(AbstractDegradation):
    """The seed's simulations: a bond breaks for good once r > break_ratio * r_c.

    At 3 r_c the exponential potential's force is 5% of its peak; once broken a
    bond carries nothing.
    """

    break_ratio: float = eqx.field(static=True, default=3.0)

    def __check_init__(self):
        check_ratio("break_ratio", self.break_ratio, 0.0, "bonds break at r > break_ratio * r_c.")

    def update(self, intact, history, r, r_c, dt):
        return intact & (r <= self.break_ratio * r_c), history

    def break_energy(self, potential):
        """g(k r_c): 0.989 C for k = 3 and the exponential potential."""
        return potential.g(self.break_ratio * potential.critical_r)
