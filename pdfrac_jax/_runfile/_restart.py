"""Restart points in a run file: the full state, in two slots written in turn.

  /restart/slot_step      [2] int64: the step each slot holds, -1 while it is written
  /restart/slot_rows      [2, n_series]: frames written per series at that step
  /restart/<slot>/<name>  one dataset per State field (u, v, a, intact, history, time,
                          step, energy sums and their pending per-node parts, ...)

A slot is marked -1, flushed, filled, flushed, then given its step: a kill at any moment
leaves the other slot whole, and a resume takes the newest whole one.
"""

import h5py
import numpy as np

from .._errors import RunFileError

SLOTS = 2


class RestartSlots:
    def __init__(self, file: h5py.File):
        self.file = file
        group = file["restart"] if "restart" in file else None
        self.series = tuple(group.attrs["series"]) if group is not None else ()

    @staticmethod
    def create(file: h5py.File, state: dict, series: tuple[str, ...], allocate=None) -> None:
        """Empty slots for `state`'s arrays; `allocate(group, name, shape, dtype)` makes
        each dataset (default: h5py's, storage allocated at the first write)."""
        group = file.create_group("restart")
        group.attrs["series"] = list(series)
        group.attrs["fields"] = [name for name, value in state.items() if value is not None]
        group.create_dataset("slot_step", data=np.full(SLOTS, -1, np.int64))
        group.create_dataset("slot_rows", data=np.zeros((SLOTS, len(series)), np.int64))
        for slot in range(SLOTS):
            for name, value in state.items():
                if value is not None:
                    value = np.asarray(value)
                    key = f"{slot}/{name}"
                    if allocate is None:
                        group.create_dataset(key, shape=value.shape, dtype=value.dtype)
                    else:
                        allocate(group, key, value.shape, value.dtype)

    def write(self, state: dict, rows: tuple[int, ...], mark: int | None = None) -> None:
        """A restart point in the older slot; `mark` orders the slots (default: the
        state's step)."""
        group = self.file["restart"]
        steps = group["slot_step"][:]
        slot = int(np.argmin(steps))  # the older (or never written) slot
        steps[slot] = -1
        group["slot_step"][:] = steps
        self.file.flush()
        for name in group.attrs["fields"]:
            group[f"{slot}/{name}"][()] = np.asarray(state[name])
        group["slot_rows"][slot] = np.asarray(rows, np.int64)
        self.file.flush()
        steps[slot] = int(state["step"]) if mark is None else mark
        group["slot_step"][:] = steps
        self.file.flush()

    def read(self) -> tuple[dict, tuple[int, ...]]:
        """(state by field name, frames per series) of the newest whole slot."""
        group = self.file["restart"]
        steps = group["slot_step"][:]
        if steps.max() < 0:
            raise RunFileError(f"{self.file.filename!r}: no complete restart point in the file.")
        slot = int(np.argmax(steps))
        state = {name: group[f"{slot}/{name}"][()] for name in group.attrs["fields"]}
        return state, tuple(int(n) for n in group["slot_rows"][slot])
