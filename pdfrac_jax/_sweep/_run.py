"""Running a sweep: every member of a batch advanced by one `vmap`ped, jit-compiled
scan, through the chunk loop that single runs use (restart points, resume, signals)."""

import contextlib
import dataclasses
import time as _time

import jax
import numpy as np

from .._driver._chunks import ChunkClock, chunk_ends, drive_chunks
from .._driver._frames import _frame
from .._driver._signals import stop_on_signals
from .._driver._solve import state_from_host
from .._errors import RunFileError
from .._fields import ENERGY_NAMES
from .._runfile._layout import from_file_layout
from .._version import __version__
from ._batch import FLAGS, Batch, finite
from ._file import SweepWriter
from ._members import Sweep, _check_csv, _member_bytes, batch_size_for, n_batches
from ._programs import _place, member_mesh
from ._progress import _sweep_progress
from ._read import _text
from ._solution import SweepSolution
from ._summary import summarize, write_csv


def solve_sweep(
    sweep: Sweep,
    *,
    output: str | None = None,
    overwrite: bool = False,
    resume: bool = False,
    restart_every: float | None = 30.0,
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
        resume: continue the interrupted sweep in `output` (the same members) from its
            newest restart point: the finished batches are kept, the batch in progress
            goes on from its restart point; the file ends bit-identical to an
            uninterrupted sweep's.
        restart_every: wall-clock seconds between restart points of the batch in
            progress (None: only when interrupted).
        batch_size: members per compiled batch (default: as many as fit the memory a
            run may use, from the scene's size estimate; a multiple of the devices; a
            resumed sweep keeps its file's).
        devices: split each batch's members over these devices (a count or a list of
            jax devices; default: one device): NamedSharding over a "members" mesh.
        progress: a progress line per batch (every 10 s off a terminal) with an ETA.
        keep_fields: keep the fields in memory (default: only without `output`).
        csv: where the summary table goes (default with output: OUTPUT.csv).

    Returns:
        A SweepSolution. A member that goes non-finite, or whose energy balance breaks,
        is flagged in status (with the step) and the others run on; nothing is raised
        for them.

    Raises:
        RunInterrupted: SIGINT or SIGTERM arrived; the sweep stopped at the next chunk
            boundary with a restart point in `output`.
        RunFileError: `output` exists (without overwrite or resume), or holds another
            sweep or a completed one (with resume).
    """
    template = sweep.template
    mesh = member_mesh(devices) if devices is not None else None
    n_dev = 1 if mesh is None else mesh.devices.size
    if resume and output is None:
        raise ValueError("solve_sweep(resume=True) needs the sweep file to continue: output=PATH.")
    writer, point = (None, None)
    if resume:
        writer, point = SweepWriter.reopen(output)
        batch_size = _resumable(writer, sweep, batch_size, n_dev)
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
    if writer is not None:
        run.writer = writer
        run.load_finished()
    elif output is not None:
        run.writer = SweepWriter.create(
            output,
            lattice=template.simulation.lattice,
            sweep=sweep,
            frame_shapes=run.frame_shapes,
            save_steps=run.save_steps,
            field_steps=run.field_steps,
            dt=template.dt,
            version=__version__,
            batch_size=batch_size,
            devices=n_dev,
            overwrite=overwrite,
        )
        run.writer.create_restart(_restart_template(sweep, batch_size))
    run.n_batch = n_batches(sweep.n_members, batch_size)
    with run.writer or contextlib.nullcontext(), stop_on_signals() as run.stop:
        for b in range(run.n_batch):
            start = b * batch_size
            members = slice(start, min(sweep.n_members, start + batch_size))
            run.batches.append((members.start, members.stop))
            if run.finished(members):
                continue
            here = point if point is not None and point["batch"] == b else None
            run.run_batch(b, members, mesh, restart_every, here)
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
                    compile_time_s=run.clock.compile,
                    batch_size=batch_size,
                    devices=n_dev,
                ),
            )
    if csv is not None:
        write_csv(csv, summary, units)
    return run.solution(summary, batch_size)


def _restart_template(sweep: Sweep, rows: int) -> dict:
    """A restart point's arrays for a batch of `rows` members (zeros: only the shapes
    and dtypes count, read from the members' states without fetching them)."""
    point = {}
    for field in dataclasses.fields(sweep.states):
        value = getattr(sweep.states, field.name)
        if value is not None:
            point[f"state_{field.name}"] = np.zeros((rows,) + value.shape[1:], value.dtype)
    point.update({f"flag_{name}": np.zeros(rows, np.int64) for name in FLAGS})
    return point


def _resumable(writer: SweepWriter, sweep: Sweep, batch_size, n_dev: int) -> int:
    """The batch size of the sweep in `writer`, after checking that `sweep` is its sweep."""
    f, path = writer.file, writer.path
    try:
        texts = _text(f["members/scene"][:])
        mine = ["" if s is None else s.to_toml() for s in sweep.scenes]
        why = ""
        if int(f.attrs["n_members"]) != sweep.n_members:
            why = f"{int(f.attrs['n_members'])} members, not {sweep.n_members}"
        elif texts != mine or list(f.attrs["keys"]) != list(sweep.parameters):
            why = "other members (scenes or varied keys)"
        elif int(f.attrs["devices"]) != n_dev:
            why = f"members split over {int(f.attrs['devices'])} device(s), not {n_dev}"
        elif batch_size is not None and int(f.attrs["batch_size"]) != batch_size:
            why = f"batches of {int(f.attrs['batch_size'])}, not {batch_size}"
        if why:
            raise RunFileError(
                f"--resume {path!r}: the file holds a sweep with {why}; resume it as it was "
                "started."
            )
    except BaseException:
        writer.close(completed=False, status=str(f.attrs.get("status", "stopped")))
        raise
    return int(f.attrs["batch_size"])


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
        self.ends = chunk_ends(self.save_steps, self.n_steps, t.check_every)
        self.writer = None
        self.stop = None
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
        self.clock = ChunkClock()
        self.batches: list = []
        self.n_batch = 1
        self.t_start = _time.perf_counter()
        self.wall = 0.0

    def load_finished(self) -> None:
        """A resumed sweep's results so far, read back from its file."""
        f = self.writer.file
        self.status = _text(f["members/status"][:])
        self.nonfinite = f["members/nonfinite_step"][:].astype(np.int64)
        for key in self.energy:
            self.energy[key][:] = f[f"energies/{key}"][:]
        for name in self.fields:
            values = f[f"fields/{name}/values"]
            for i in range(self.n):
                self.fields[name][i] = from_file_layout(name, values[i])

    def finished(self, members: slice) -> bool:
        return all(s != "pending" for s in self.status[members])

    def run_batch(self, b: int, members: slice, mesh, restart_every, point) -> None:
        """Members `members` through the chunk loop, from their start states or from
        the restart point `point` of this batch."""
        varied, states = self.sweep.batch(members.start, members.stop)
        done, flags = 0, None
        if point is not None:  # its rows past the batch's members are a mesh's padding
            size = members.stop - members.start
            rows = {name: value[:size] for name, value in point["states"].items()}
            states = state_from_host(rows, states, self.writer.path)
            done, flags = point["step"], point["flags"]
        varied, shared, states = _place(mesh, varied, self.sweep.shared, states)
        placed = jax.tree_util.tree_leaves(states)[0].shape[0]  # with padding for the mesh
        batch = Batch(self, b, members, varied, shared, flags)
        drive_chunks(
            batch,
            states,
            ends=self.ends,
            save_steps=set(self.frame_index),
            n_steps=self.n_steps,
            check_every=self.sweep.template.check_every,
            check_energy=self.check_energy,
            frame_energies=self.saveat.energies,
            clock=self.clock,
            compile_key=lambda length: (length, placed),
            done=done,
            stop=self.stop,
            restart_every=restart_every,
        )
        batch.close()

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
            finite=np.asarray(finite(self.status)),
            nonfinite_step=self.nonfinite,
            times=np.asarray(self.save_steps, np.float64) * self.dt,
            steps=np.asarray(self.save_steps),
            energies=self.energy,
            fields=self.fields,
            summary=summary,
            batches=self.batches,
            wall_time=self.wall,
            compile_time=c.compile,
            member_ms_per_step=c.ms_per_step,
        )
