"""Running a sweep: every member of a batch advanced by one `vmap`ped, jit-compiled scan."""

import contextlib
import time as _time

import jax
import numpy as np

from .._driver._checks import ENERGY_CHECK_FROM, balance
from .._driver._frames import _frame
from .._driver._loop import _chunk_ends
from .._fields import ENERGY_NAMES
from .._runfile._layout import from_file_layout
from .._version import __version__
from ._file import SweepWriter
from ._members import Sweep, _check_csv, _member_bytes, batch_size_for, n_batches
from ._programs import (
    _place,
    batch_advance,
    batch_balance,
    batch_first_nonfinite,
    batch_frame,
    member_mesh,
)
from ._progress import _sweep_progress
from ._solution import SweepSolution
from ._summary import summarize, write_csv


def solve_sweep(
    sweep: Sweep,
    *,
    output: str | None = None,
    overwrite: bool = False,
    batch_size: int | None = None,
    devices=None,
    progress: bool = False,
    keep_fields: bool | None = None,
    csv: str | None = None,
) -> SweepSolution:
    """Run every member of a sweep: batches of members through one vmapped program.

    Arguments:
        sweep: the members (`Sweep.from_scene` or `Sweep.from_setups`).
        output: an HDF5 sweep file (a member axis on every dataset; layout in
            `pdfrac_jax.read_sweep`), flushed after every frame; the summary also goes
            to `csv` (default: the output's name with .csv).
        overwrite: replace existing output and CSV files (never any other file).
        batch_size: members per compiled batch (default: as many as fit the memory a
            run may use, from the scene's size estimate; a multiple of the devices).
        devices: split each batch's members over these devices (a count or a list of
            jax devices; default: one device): NamedSharding over a "members" mesh.
        progress: a progress line per batch (every 10 s off a terminal) with an ETA.
        keep_fields: keep the fields in memory (default: only without `output`).
        csv: where the summary table goes (default with output: OUTPUT.csv).

    Returns:
        A SweepSolution. A member that goes non-finite, or whose energy balance breaks,
        is flagged in status (with the step) and the others run on; nothing is raised.
    """
    template = sweep.template
    mesh = member_mesh(devices) if devices is not None else None
    n_dev = 1 if mesh is None else mesh.devices.size
    if batch_size is None:
        batch_size = batch_size_for(_member_bytes(template), sweep.n_members, n_dev)
    if batch_size < 1:
        raise ValueError(f"batch_size = {batch_size} must be >= 1.")
    if n_dev > 1 and batch_size % n_dev:
        raise ValueError(
            f"batch_size = {batch_size} must be a multiple of the {n_dev} devices it is split over."
        )
    if output is not None and csv is None:
        csv = output.rsplit(".", 1)[0] + ".csv"
    if csv is not None:
        _check_csv(csv, overwrite)
    run = _SweepRun(sweep, output is None if keep_fields is None else keep_fields, progress)
    if output is not None:
        run.writer = SweepWriter.create(
            output,
            lattice=template.simulation.lattice,
            sweep=sweep,
            frame_shapes=run.frame_shapes,
            save_steps=run.save_steps,
            field_steps=run.field_steps,
            dt=template.dt,
            version=__version__,
            overwrite=overwrite,
        )
    run.n_batch = n_batches(sweep.n_members, batch_size)
    with run.writer or contextlib.nullcontext():
        for b in range(run.n_batch):
            start = b * batch_size
            run.run_batch(b, slice(start, min(sweep.n_members, start + batch_size)), mesh)
        run.wall = _time.perf_counter() - run.t_start
        summary, units = summarize(
            sweep,
            run.status,
            run.nonfinite,
            run.save_steps,
            template.dt,
            run.energy,
            run.read_field,
            run.field_steps,
        )
        if run.writer is not None:
            run.writer.write_summary(summary, units)
            run.writer.close(
                completed=True,
                attrs=dict(
                    wall_time_s=run.wall,
                    compile_time_s=run.clock["compile"],
                    batch_size=batch_size,
                    devices=n_dev,
                ),
            )
    if csv is not None:
        write_csv(csv, summary, units)
    return run.solution(summary, batch_size)


class _SweepRun:
    """A sweep in progress: its plan (save steps, chunks), results so far, and clock."""

    def __init__(self, sweep: Sweep, keep_fields: bool, progress: bool):
        t = sweep.template
        self.sweep, self.keep_fields = sweep, keep_fields
        self.n, self.n_steps, self.saveat, self.dt = sweep.n_members, t.n_steps, t.saveat, t.dt
        self.save_steps = [s for s in self.saveat.all_steps if s <= self.n_steps]
        field_steps = {
            name: [s for s in self.save_steps if name in self.saveat.fields_at(s)]
            for name in self.saveat.all_fields
        }
        self.field_steps = {k: v for k, v in field_steps.items() if v}
        self.field_index = {k: {s: i for i, s in enumerate(v)} for k, v in self.field_steps.items()}
        self.frame_index = {s: i for i, s in enumerate(self.save_steps)}
        self.check_energy = t.energy_tolerance > 0 and t.simulation.track_energy
        self.frame_shapes = jax.eval_shape(
            lambda s: _frame(t.simulation, s, tuple(self.field_steps), self.saveat.energies),
            t.state,
        )
        self.ends = _chunk_ends(self.save_steps, self.n_steps, t.check_every)
        self.writer = None
        self.status = ["pending"] * self.n
        self.nonfinite = np.full(self.n, -1, np.int64)
        shape = (self.n, len(self.save_steps))
        self.energy = (
            {k: np.full(shape, np.nan) for k in ENERGY_NAMES} if self.saveat.energies else {}
        )
        self.fields = {}
        if keep_fields:
            for name, steps in self.field_steps.items():
                spec = self.frame_shapes[name]
                self.fields[name] = np.full((self.n, len(steps)) + spec.shape, np.nan, spec.dtype)
        self.report = _sweep_progress(self.n, self.n_steps) if progress else None
        self.clock = dict(compile=0.0, steady=0.0, steady_member_steps=0, last_done=None)
        self.compiled: set = set()
        self.batches: list = []
        self.n_batch = 1
        self.t_start = _time.perf_counter()
        self.wall = 0.0

    def run_batch(self, b: int, members: slice, mesh) -> None:
        """Members `members` through the chunks, pipelined: each chunk is queued before
        the previous one's frame is fetched and written."""
        sweep, saveat = self.sweep, self.saveat
        size = members.stop - members.start
        self.batches.append((members.start, members.stop))
        varied, states = sweep.batch(members.start, members.stop)
        varied, shared, states = _place(mesh, varied, sweep.shared, states)
        placed = jax.tree_util.tree_leaves(states)[0].shape[0]  # with padding for the mesh
        batch = _Batch(b, members, size, varied, shared)
        if self.save_steps and self.save_steps[0] == 0:
            first = batch_frame(varied, shared, states, saveat.fields_at(0), saveat.energies)
            self._keep(batch, first, 0)
        pending, current, last_check = None, 0, 0
        for target in self.ends:
            chunk = target - current
            t0 = _time.perf_counter()
            start, states = states, batch_advance(varied, shared, states, chunk)
            is_new = (chunk, placed) not in self.compiled
            if is_new:  # the call returned after compiling
                self.clock["compile"] += _time.perf_counter() - t0
                self.compiled.add((chunk, placed))
            frame = None
            if target in self.frame_index:
                frame = batch_frame(
                    varied, shared, states, saveat.fields_at(target), saveat.energies
                )
            # A frame with energies serves the energy check (as in a single run's loop);
            # otherwise the balance alone every check_every steps.
            frame_checks = frame is not None and saveat.energies
            check = None
            due = target - last_check >= sweep.template.check_every or target == self.n_steps
            if self.check_energy and due and not frame_checks:
                check = batch_balance(varied, shared, states)
            if check is not None or frame_checks:
                last_check = target
            job = dict(
                start=start,
                state=states,
                target=target,
                chunk=chunk,
                frame=frame,
                check=check,
                compiled=is_new,
                queued=_time.perf_counter(),
            )
            if pending is not None:
                self._finish(batch, pending)
            pending, current = job, target
        if pending is not None:
            self._finish(batch, pending)
        self._close_batch(batch)

    def _finish(self, batch, job) -> None:
        """Host side of a queued chunk: wait, flag members, write its frame."""
        size = batch.size
        bad = np.asarray(job["state"].nonfinite_step)[:size]  # waits for the chunk
        now = _time.perf_counter()
        if not job["compiled"] and self.clock["last_done"] is not None:
            # Completion to completion: the chunk's device time (and its frame's).
            self.clock["steady"] += now - max(self.clock["last_done"], job["queued"])
            self.clock["steady_member_steps"] += job["chunk"] * size
        self.clock["last_done"] = now
        new = (bad >= 0) & (batch.nonfinite < 0)
        if new.any():  # the exact step, by re-running the chunk with a check per step
            exact = batch_first_nonfinite(batch.varied, batch.shared, job["start"], job["chunk"])
            batch.nonfinite = np.where(new, np.asarray(exact)[:size], batch.nonfinite)
        target = job["target"]
        totals = None
        if job["frame"] is not None:
            frame = self._keep(batch, job["frame"], target)
            if "energies" in frame:
                totals = balance(frame["energies"])
        if job["check"] is not None:
            totals = (np.asarray(x)[:size] for x in job["check"])
        if self.check_energy and totals is not None:
            residual, scale = totals
            fresh = (batch.broken < 0) & (batch.nonfinite < 0) & (batch.energy_inf < 0)
            infinite = ~(np.isfinite(residual) & np.isfinite(scale))
            batch.energy_inf[fresh & infinite] = target
            if target >= ENERGY_CHECK_FROM:
                over = np.abs(residual) > self.sweep.template.energy_tolerance * scale
                batch.broken[fresh & ~infinite & over] = target
        if self.report is not None:
            self.report(batch.index, self.n_batch, batch.members, target)

    def _keep(self, batch, frame, target) -> dict:
        """A batch's frame on the host: written, kept, and returned."""
        frame = jax.tree.map(lambda x: np.asarray(x)[: batch.size], jax.device_get(frame))
        names = {
            name: self.field_index[name][target]
            for name in self.field_steps
            if target in self.field_index[name]
        }
        members = batch.members
        if self.writer is not None:
            self.writer.write_frame(members, self.frame_index[target], names, frame)
        if "energies" in frame:
            for key in ENERGY_NAMES:
                self.energy[key][members, self.frame_index[target]] = frame["energies"][key]
        for name, k in names.items():
            if name in self.fields:
                self.fields[name][members, k] = frame[name]
        return frame

    def _close_batch(self, batch) -> None:
        dt, tol = self.dt, self.sweep.template.energy_tolerance
        for i in range(batch.size):
            m = batch.members.start + i
            step_bad, inf_at, broke = batch.nonfinite[i], batch.energy_inf[i], batch.broken[i]
            if step_bad >= 0:
                self.nonfinite[m] = step_bad
            if step_bad >= 0 and not 0 <= inf_at < step_bad:
                self.status[m] = f"non-finite at step {step_bad} (t = {step_bad * dt:.6g} s)"
            elif inf_at >= 0:
                self.status[m] = (
                    f"non-finite energy at step {inf_at} (t = {inf_at * dt:.6g} s; float32 "
                    "overflow: the load is too large)"
                )
            elif broke >= 0:
                self.status[m] = (
                    f"energy balance broken at step {broke} (t = {broke * dt:.6g} s, tolerance "
                    f"{tol})"
                )
            else:
                self.status[m] = "completed"
        if self.writer is not None:
            status = self.status[batch.members]
            self.writer.write_members(
                batch.members,
                status=status,
                finite=_finite(status),
                nonfinite_step=self.nonfinite[batch.members],
                completed=[s == "completed" for s in status],
            )

    def read_field(self, name, i):
        """Member i's frames of a field, from memory or from the file being written."""
        if name in self.fields:
            return self.fields[name][i]
        if self.writer is not None:
            return from_file_layout(name, self.writer.file[f"fields/{name}/values"][i])
        return None

    def solution(self, summary, batch_size) -> SweepSolution:
        c = self.clock
        return SweepSolution(
            parameters=self.sweep.parameters,
            units=self.sweep.units,
            status=self.status,
            finite=np.asarray(_finite(self.status)),
            nonfinite_step=self.nonfinite,
            times=np.asarray(self.save_steps, np.float64) * self.dt,
            steps=np.asarray(self.save_steps),
            energies=self.energy,
            fields=self.fields,
            summary=summary,
            batches=self.batches,
            wall_time=self.wall,
            compile_time=c["compile"],
            member_ms_per_step=(
                1e3 * c["steady"] / c["steady_member_steps"]
                if c["steady_member_steps"]
                else float("nan")
            ),
        )


class _Batch:
    """One batch's members, its placed arrays, and its per-member flags (step or -1)."""

    def __init__(self, index, members, size, varied, shared):
        self.index, self.members, self.size = index, members, size
        self.varied, self.shared = varied, shared
        self.nonfinite = np.full(size, -1, np.int64)
        self.energy_inf = np.full(size, -1, np.int64)
        self.broken = np.full(size, -1, np.int64)


def _finite(status) -> list[bool]:
    return [not s.startswith("non-finite") for s in status]
