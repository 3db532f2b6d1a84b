"""What a differentiable run reports: a function of the state at the observation steps."""

import abc

import equinox as eqx


class AbstractObservable(eqx.Module):
    """A quantity read from a state, smooth in it (so gradients pass through).

    `__call__(sim, state)` returns an array (a fixed shape for every state).
    """

    @abc.abstractmethod
    def __call__(self, sim, state):
        """The observed value (SI units, see the subclass)."""
