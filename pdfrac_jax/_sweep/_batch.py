"""A sweep batch's side of the chunk loop (`pdfrac_jax/_driver/_chunks.py`): members
advanced by one vmapped program; a member that goes non-finite or breaks its energy
balance is flagged with the step and the others run on."""

import jax
import numpy as np

from .._driver._checks import ENERGY_CHECK_FROM, balance
from .._driver._chunks import interruption
from .._driver._loop import host_state
from .._fields import ENERGY_NAMES
from ._programs import batch_advance, batch_balance, batch_first_nonfinite, batch_frame

FLAGS = ("nonfinite", "energy_inf", "broken")  # per member: the step it was flagged at, or -1


class Batch:
    """Members `members` of a sweep run `run`, placed on the mesh (varied, shared), with
    the step each was flagged at (-1: not)."""

    def __init__(self, run, index: int, members: slice, varied, shared, flags=None):
        self.run, self.index, self.members = run, index, members
        self.size = members.stop - members.start
        self.varied, self.shared = varied, shared
        for name in FLAGS:
            value = np.full(self.size, -1, np.int64) if flags is None else flags[name]
            setattr(self, name, np.asarray(value, np.int64)[: self.size].copy())

    def advance(self, states, n):
        return batch_advance(self.varied, self.shared, states, n)

    def frame(self, states, target):
        saveat = self.run.saveat
        fields = saveat.fields_at(target)
        return batch_frame(self.varied, self.shared, states, fields, saveat.energies)

    def balance(self, states):
        return batch_balance(self.varied, self.shared, states)

    def first_frame(self, states):
        self.keep(self.frame(states, 0), 0)

    def finish(self, chunk) -> None:
        """Host side of a queued chunk: wait, flag members, write its frame."""
        run, size = self.run, self.size
        bad = np.asarray(chunk.state.nonfinite_step)[:size]  # waits for the chunk
        run.clock.finished(chunk, weight=size)
        new = (bad >= 0) & (self.nonfinite < 0)
        if new.any():  # the exact step, by re-running the chunk with a check per step
            exact = batch_first_nonfinite(self.varied, self.shared, chunk.start, chunk.length)
            self.nonfinite = np.where(new, np.asarray(exact)[:size], self.nonfinite)
        target = chunk.target
        totals = None
        if chunk.frame is not None:
            frame = self.keep(chunk.frame, target)
            if "energies" in frame:
                totals = balance(frame["energies"])
        if chunk.check is not None:
            totals = (np.asarray(x)[:size] for x in chunk.check)
        if run.check_energy and totals is not None:
            residual, scale = totals
            fresh = (self.broken < 0) & (self.nonfinite < 0) & (self.energy_inf < 0)
            infinite = ~(np.isfinite(residual) & np.isfinite(scale))
            self.energy_inf[fresh & infinite] = target
            if target >= ENERGY_CHECK_FROM:
                over = np.abs(residual) > run.sweep.template.energy_tolerance * scale
                self.broken[fresh & ~infinite & over] = target
        if run.report is not None:
            run.report(self.index, run.n_batch, self.members, target)

    def keep(self, frame, target) -> dict:
        """A frame on the host: written, kept, and returned."""
        run = self.run
        frame = jax.tree.map(lambda x: np.asarray(x)[: self.size], jax.device_get(frame))
        names = {
            name: run.field_index[name][target]
            for name in run.field_steps
            if target in run.field_index[name]
        }
        members = self.members
        if run.writer is not None:
            run.writer.write_frame(members, run.frame_index[target], names, frame)
        if "energies" in frame:
            for key in ENERGY_NAMES:
                run.energy[key][members, run.frame_index[target]] = frame["energies"][key]
        for name, k in names.items():
            if name in run.fields:
                run.fields[name][members, k] = frame[name]
        return frame

    def restart_point(self, states, target) -> None:
        """The batch's states and flags at `target`, ordered by (batch, step)."""
        run = self.run
        if run.writer is None:
            return
        point = {f"state_{k}": v for k, v in host_state(states).items() if v is not None}
        point.update({f"flag_{name}": getattr(self, name) for name in FLAGS})
        run.writer.write_restart(point, self.index, target)

    def interrupted(self, target):
        run = self.run
        within = f" in batch {self.index + 1} of {run.n_batch}"
        raise interruption(run.stop, target, run.n_steps, run.dt, run.writer, within)

    def close(self) -> None:
        """Each member's outcome, in memory and in the file."""
        run = self.run
        dt, tol = run.dt, run.sweep.template.energy_tolerance
        for i in range(self.size):
            m = self.members.start + i
            step_bad, inf_at, broke = self.nonfinite[i], self.energy_inf[i], self.broken[i]
            if step_bad >= 0:
                run.nonfinite[m] = step_bad
            if step_bad >= 0 and not 0 <= inf_at < step_bad:
                run.status[m] = f"non-finite at step {step_bad} (t = {step_bad * dt:.6g} s)"
            elif inf_at >= 0:
                run.status[m] = (
                    f"non-finite energy at step {inf_at} (t = {inf_at * dt:.6g} s; float32 "
                    "overflow: the load is too large)"
                )
            elif broke >= 0:
                run.status[m] = (
                    f"energy balance broken at step {broke} (t = {broke * dt:.6g} s, tolerance "
                    f"{tol})"
                )
            else:
                run.status[m] = "completed"
        if run.writer is not None:
            status = run.status[self.members]
            run.writer.write_members(
                self.members,
                status=status,
                finite=finite(status),
                nonfinite_step=run.nonfinite[self.members],
                completed=[s == "completed" for s in status],
            )


def finite(status) -> list[bool]:
    return [not s.startswith("non-finite") for s in status]
