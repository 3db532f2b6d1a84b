"""The time-function interface: a dimensionless load factor f(t), t in seconds."""

import abc

import equinox as eqx
from jaxtyping import Array, Float


class AbstractTimeFunction(eqx.Module):
    """Dimensionless load factor f(t), t in seconds."""

    @abc.abstractmethod
    def __call__(self, t: Float[Array, ""]) -> Float[Array, ""]: ...

    def scaled(self, time) -> "AbstractTimeFunction":
        """The same factor of a time measured in units of `time` (s): f^(t^) = f(time t^).
        The default suits factors that do not depend on t."""
        return self
