"""No degradation: bonds never break (an elastic run)."""

from ._base import AbstractDegradation


class NoDegradation(AbstractDegradation):
    """No degradation: gamma = 1 for every bond that exists (bonds never break)."""

    def update(self, intact, history, r, r_c, dt):
        return intact, history
