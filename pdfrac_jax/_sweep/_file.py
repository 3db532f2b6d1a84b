"""The sweep file: one HDF5 file with a member axis, written batch by batch and flushed
frame by frame; read back whole or one member at a time (as a run file's RunData).

Layout (2D arrays as in a run file: row = y, column = x, vector components last):
  /                          attrs: format "pdfrac sweep", version, n_members, n_steps,
                             dt (s), keys, completed, status
  /scene                     TOML text of the base scene ("" for members made in Python)
  /grid/x, /grid/y           node coordinates (m); /grid/material (node mask)
  /members/<key>             [n_members] the varied values, attrs units
  /members/scene             [n_members] each member's scene TOML
  /members/status            [n_members] "pending", "completed", "non-finite at step ...",
                             "energy balance broken at step ..."
  /members/finite            [n_members] bool; /members/nonfinite_step (-1: finite)
  /members/completed         [n_members] bool
  /time, /steps              [n_frames] (s, and step index)
  /energies/<name>           [n_members, n_frames] (J/m), NaN until written
  /reactions/force, /reactions/displacement  [n_members, n_frames, n_motions, 2] (N/m,
                             m) with prescribed motion (as a run file's), NaN until written
  /fields/<name>/values      [n_members, n_saved, ny, nx(, 2)], NaN until written
  /fields/<name>/time        [n_saved] (s)
  /summary/<column>          [n_members] the summary table (also written as CSV)
  /restart                   restart points (as a run file's, `pdfrac_jax/_runfile/_restart.py`):
                             state_<field> [batch members, ...] and flag_<name> [batch members]
                             of the batch in progress; slot_rows (batch, step)
"""

import h5py
import numpy as np

from .._errors import RunFileError
from .._fields import ENERGY_NAMES, FIELDS, energy_units, reaction_units
from .._runfile._layout import file_shape, open_run_file, to_file_layout, write_grid
from .._runfile._restart import RestartSlots
from .._runfile._writer import create_in_place, reaction_labels, status_on_exit

FORMAT = "pdfrac sweep"


def allocated(group, name, shape, dtype, **options):
    """A dataset whose whole storage is allocated (and NaN-filled) now: a sweep's frames
    and restart points are then written in place, so a kill never leaves the file's
    metadata half-updated by an allocation (a killed writer's later allocations are
    what HDF5 cannot recover; measured: frames written before a kill came back as
    fill values after two resumes when the fields were gzip chunks allocated per write)."""
    dcpl = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
    dcpl.set_alloc_time(h5py.h5d.ALLOC_TIME_EARLY)
    return group.create_dataset(name, shape=shape, dtype=dtype, dcpl=dcpl, **options)


class SweepWriter:
    """Writes a sweep's frames member rows at a time; flushed after every frame."""

    def __init__(self, path: str, file: h5py.File):
        self.path = path
        self.file = file

    @classmethod
    def create(
        cls,
        path: str,
        *,
        lattice,
        sweep,
        frame_shapes: dict,
        save_steps: list[int],
        field_steps: dict[str, list[int]],
        dt: float,
        version: str,
        batch_size: int,
        devices: int,
        overwrite: bool = False,
    ) -> "SweepWriter":
        """A new sweep file with every dataset at its final size (NaN-filled); the batch
        size and device count are kept, since a resumed sweep must batch as it did."""
        n = sweep.n_members

        def build(f):
            f.attrs.update(
                format=FORMAT,
                version=version,
                n_members=n,
                n_steps=sweep.template.n_steps,
                dt=dt,
                keys=list(sweep.parameters),
                completed=False,
                status="running",
                batch_size=batch_size,
                devices=devices,
                units="SI (m, s, kg; energies J/m per unit thickness)"
                if lattice.dim == 2
                else "SI (m, s, kg)",
            )
            f.attrs["dt_units"] = "s"
            base = sweep.template.scene
            f.create_dataset(
                "scene", data="" if base is None else base.to_toml(), dtype=h5py.string_dtype()
            )
            write_grid(f, lattice)
            m = f.create_group("members")
            for key, values in sweep.parameters.items():
                data = np.asarray(values)
                if data.dtype.kind in "OUS":
                    data = data.astype(h5py.string_dtype())
                m.create_dataset(key, data=data).attrs["units"] = sweep.units.get(key, "")
            texts = ["" if s is None else s.to_toml() for s in sweep.scenes]
            m.create_dataset(
                "scene", data=np.asarray(texts, dtype=object), dtype=h5py.string_dtype()
            )
            m.create_dataset(
                "status", data=np.asarray(["pending"] * n, dtype=object), dtype=h5py.string_dtype()
            )
            m.create_dataset("finite", data=np.ones(n, bool))
            m.create_dataset("nonfinite_step", data=np.full(n, -1, np.int64))
            m.create_dataset("completed", data=np.zeros(n, bool))
            f.create_dataset("time", data=np.asarray(save_steps, np.float64) * dt)
            f["time"].attrs["units"] = "s"
            f.create_dataset("steps", data=np.asarray(save_steps, np.int64))
            e = f.create_group("energies")
            if "energies" in frame_shapes:
                for key in ENERGY_NAMES:
                    ds = allocated(
                        e,
                        key,
                        (n, len(save_steps)),
                        frame_shapes["energies"][key].dtype,
                        fillvalue=np.nan,
                    )
                    ds.attrs["units"] = energy_units(lattice.dim)
            if "reactions" in frame_shapes:
                r = f.create_group("reactions")
                for attr, labels in reaction_labels(sweep.template.simulation).items():
                    r.attrs[attr] = labels
                for key, shape in frame_shapes["reactions"].items():
                    allocated(
                        r,
                        key,
                        (n, len(save_steps)) + shape.shape,
                        shape.dtype,
                        fillvalue=np.nan,
                    ).attrs["units"] = reaction_units(key, lattice.dim)
            fg = f.create_group("fields")
            for name, steps in field_steps.items():
                spec = FIELDS[name]
                shape = file_shape(name, frame_shapes[name].shape)
                ds = allocated(
                    fg,
                    f"{name}/values",
                    (n, len(steps)) + shape,
                    frame_shapes[name].dtype,
                    fillvalue=np.nan,
                )
                ds.attrs["units"] = spec.units
                fg.create_dataset(f"{name}/time", data=np.asarray(steps, np.float64) * dt)
                fg[f"{name}/time"].attrs["units"] = "s"
            f.flush()
            return cls(path, f)

        return create_in_place(path, build, overwrite=overwrite)

    @classmethod
    def reopen(cls, path: str) -> tuple["SweepWriter", dict | None]:
        """An interrupted sweep file opened to continue, and its newest restart point
        ({"batch", "step", "states", "flags"}; None before the first one)."""
        f = open_run_file(path, "r+")
        try:
            if f.attrs.get("format") != FORMAT:
                raise RunFileError(f"--resume {path!r} is an HDF5 file but not a sweep file.")
            if bool(f.attrs.get("completed", False)):
                raise RunFileError(f"--resume {path!r}: the sweep is completed; nothing to run.")
            point = None
            if "restart" in f and f["restart/slot_step"][:].max() >= 0:
                saved, (batch, step) = RestartSlots(f).read()
                point = dict(
                    batch=batch,
                    step=step,
                    states={k[6:]: v for k, v in saved.items() if k.startswith("state_")},
                    flags={k[5:]: v for k, v in saved.items() if k.startswith("flag_")},
                )
        except BaseException:
            f.close()
            raise
        return cls(path, f), point

    def create_restart(self, point: dict) -> None:
        """The restart slots, allocated at their final size before the first batch runs
        (`point`: a full batch's arrays; a smaller last batch is padded to it)."""
        RestartSlots.create(self.file, point, ("batch", "step"), allocate=allocated)
        self.file.flush()

    def write_restart(self, point: dict, batch: int, step: int) -> None:
        """A restart point of batch `batch` at `step` (host arrays by name; rows past
        the batch's members repeat its last member, to the slots' size)."""
        f = self.file
        rows = f["restart/0/flag_nonfinite"].shape[0]
        point = {k: _pad_rows(v, rows) for k, v in point.items()}
        RestartSlots(f).write(point, (batch, step), mark=batch * (f.attrs["n_steps"] + 1) + step)

    def write_frame(self, members: slice, frame_index: int, field_index: dict, frame: dict):
        """One frame of a batch: frame[name] has a leading member axis."""
        f = self.file
        for name, k in field_index.items():
            values = np.asarray(frame[name])
            rows = np.stack([to_file_layout(name, v) for v in values])
            f[f"fields/{name}/values"][members, k] = rows
        if "energies" in frame:
            for key in ENERGY_NAMES:
                f[f"energies/{key}"][members, frame_index] = np.asarray(frame["energies"][key])
        for key, values in frame.get("reactions", {}).items():
            f[f"reactions/{key}"][members, frame_index] = np.asarray(values)
        f.flush()

    def write_members(self, members: slice, *, status, finite, nonfinite_step, completed):
        m = self.file["members"]
        m["status"][members] = np.asarray(status, dtype=object)
        m["finite"][members] = np.asarray(finite, bool)
        m["nonfinite_step"][members] = np.asarray(nonfinite_step, np.int64)
        m["completed"][members] = np.asarray(completed, bool)
        self.file.flush()

    def write_summary(self, table: dict[str, np.ndarray], units: dict[str, str]):
        g = self.file.require_group("summary")
        for name, values in table.items():
            values = np.asarray(values)
            if values.dtype.kind in "OUS":
                values = values.astype(object)
                ds = g.create_dataset(name, data=values, dtype=h5py.string_dtype())
            else:
                ds = g.create_dataset(name, data=values)
            ds.attrs["units"] = units.get(name, "")
        self.file.flush()

    def close(self, *, completed: bool, status: str = "", attrs: dict | None = None):
        if self.file is None:
            return
        try:
            self.file.attrs["completed"] = completed
            self.file.attrs["status"] = status or ("completed" if completed else "stopped")
            for k, v in (attrs or {}).items():
                self.file.attrs[k] = v
        finally:
            self.file.close()
            self.file = None

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if self.file is not None:
            self.close(completed=False, status=status_on_exit(exc))


def _pad_rows(value, rows: int) -> np.ndarray:
    value = np.asarray(value)
    if value.shape[0] >= rows:
        return value
    return np.concatenate([value] + [value[-1:]] * (rows - value.shape[0]))
