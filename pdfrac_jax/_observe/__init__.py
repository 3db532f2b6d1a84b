"""Differentiable runs: observables of the state at regular steps (`observe`)."""

from ._base import AbstractObservable as AbstractObservable
from ._damage import CrackExtent as CrackExtent
from ._damage import DamageIntegral as DamageIntegral
from ._energy import Energy as Energy
from ._probe import Probe as Probe
from ._reaction import Reaction as Reaction
from ._run import observe as observe
