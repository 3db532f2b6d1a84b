"""What a run returns."""

import equinox as eqx
import numpy as np

from .._state import State


class Solution(eqx.Module):
    """The saved frames of a run and its final state.

    times: times (s) of all frames; steps: their step indices; energies: {name:
    [n_frames]} (J/m in 2D); fields: {name: [n_saved, ...]} (the solver's layout,
    components first), saved at field_times {name: [n_saved]} (s). Empty when the
    frames went to a file only.
    wall_time: the whole solve (s); compile_time: the calls that compiled a new scan
    length (the steps themselves then run queued); ms_per_step: completion-to-completion
    time per step of the other chunks (steady state, including the saved frames' compute).
    reactions: with prescribed motion or impactors, {name: {"force": [n_frames, d] (N/m in 2D),
    "displacement": [n_frames, d] (m), "kind", "components"}} at the frames with
    energies (as `RunData.reactions`).
    """

    times: np.ndarray
    steps: np.ndarray
    fields: dict
    field_times: dict
    energies: dict
    state: State
    wall_time: float
    compile_time: float
    ms_per_step: float
    reactions: dict = eqx.field(default_factory=dict)
