"""The seed's influence function J(s) = 1 - s."""

from ._base import AbstractInfluence


class LinearInfluence(AbstractInfluence):
    """J(s) = 1 - s (the seed's simulations)."""

    def profile(self, s):
        return 1.0 - s
