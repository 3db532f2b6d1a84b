"""What a sweep returns."""

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class SweepSolution:
    """What a sweep returns.

    parameters, units: the members' varied values (SI) as in the Sweep; status: per
    member "completed", "non-finite at step N (t = ... s)" or "energy balance broken at
    step N ..."; finite, nonfinite_step: per member; times (s), steps: the saved
    frames; energies {name: [n_members, n_frames]} (J/m); fields {name: [n_members,
    n_saved, ...]} (kept when there is no output file); summary: the per-member table
    (see `summarize`); batches: member ranges run together; wall_time (s),
    compile_time (s, the calls that compiled), member_ms_per_step: steady-state wall
    time per step per member (ms).
    """

    parameters: dict
    units: dict
    status: list
    finite: np.ndarray
    nonfinite_step: np.ndarray
    times: np.ndarray
    steps: np.ndarray
    energies: dict
    fields: dict
    summary: dict
    batches: list
    wall_time: float
    compile_time: float
    member_ms_per_step: float
