"""The run-file writer: layout first, then frames appended and flushed one by one,
restart points, and the outcome recorded at close."""

import contextlib
import os
import time

import h5py
import numpy as np

from .._conditions import AXES
from .._errors import RunFileError, RunInterrupted, SimulationError
from .._fields import ENERGY_NAMES, FIELDS, energy_units, reaction_units
from ._layout import (
    Series,
    check_output,
    file_shape,
    grid_to_file,
    new_series,
    open_run_file,
    to_file_layout,
    write_grid,
)
from ._restart import RestartSlots
from ._xdmf import write_xdmf


class H5Writer:
    """Appends frames to a run file as they come; every frame is flushed (durable) at once.

    All datasets exist before the first frame (a frame then only appends rows): their
    shapes and dtypes come from `frame_shapes` ({field or "energies": ShapeDtypeStruct,
    as `jax.eval_shape` of the frame gives}), the planned frame counts `planned` ({field:
    n}) size the per-frame views, and `state` (host arrays) the restart slots.
    Use `H5Writer.create` for a new run and `H5Writer.reopen` to resume one.
    """

    def __init__(self, path: str, file: h5py.File, lattice):
        self.path = path
        self.file = file
        self.lattice = lattice
        self.restart = RestartSlots(file)
        self._xdmf_written = -np.inf
        names = ["time"] + [f"energies/{k}" for k in file["energies"]]
        names += [f"reactions/{k}" for k in file.get("reactions", {})]
        names += [f"quasi_static/{k}" for k in file.get("quasi_static", {})]
        for field in file["fields"]:
            names += [f"fields/{field}/values", f"fields/{field}/time"]
        self.series = {name: Series(file[name]) for name in names}

    @classmethod
    def create(
        cls,
        path: str,
        *,
        lattice,
        frame_shapes: dict,
        planned: dict[str, int],
        state: dict,
        scene_toml: str,
        title: str,
        version: str,
        parameters: dict[str, tuple[float, str]],
        overwrite: bool = False,
        conditions: dict | None = None,
        extra: dict | None = None,
    ) -> "H5Writer":
        """A new run file at `path` holding the layout, the parameters and a restart point
        at the start `state`; built under a temporary name and renamed into place.
        conditions: {"motions": `reaction_labels`, "no_fail": node mask or None}
        (`condition_layout`), for the reactions' datasets and the no-fail mask.
        extra: {"attrs": root attributes, "series": {group/name: (dtype, units)}}, more
        series with one row per frame (`write_frame(t, {group: {name: row}})`)."""

        def build(f):
            cls._layout(f, lattice, frame_shapes, planned, scene_toml, title, version, parameters)
            _condition_layout(f, conditions or {}, frame_shapes)
            f.attrs.update((extra or {}).get("attrs", {}))
            for name, (dtype, units) in (extra or {}).get("series", {}).items():
                new_series(f, name, dtype, units)
            RestartSlots.create(f, state, series=cls._series_names(planned))
            f.flush()
            writer = cls(path, f, lattice)
            writer.restart.write(state, writer.rows())
            writer._mark_written()
            return writer

        return create_in_place(path, build, overwrite=overwrite)

    @classmethod
    def reopen(cls, path: str, *, lattice) -> tuple["H5Writer", dict]:
        """An interrupted run file opened to continue: truncated to its newest restart
        point, whose state (host arrays by State field name) is returned."""
        check_output(path, resume=True)
        f = open_run_file(path, "r+")
        try:
            if "restart" not in f:
                raise RunFileError(f"--resume {path!r}: the file holds no restart point.")
            if bool(f.attrs.get("completed", False)):
                raise RunFileError(f"--resume {path!r}: the run is already complete.")
            f.attrs["status"] = "running (resumed)"
            f.flush()
            writer = cls(path, f, lattice)
            state, rows = writer.restart.read()
            writer._truncate(rows)
        except BaseException:
            f.close()
            raise
        return writer, state

    @staticmethod
    def _series_names(planned: dict[str, int]) -> tuple[str, ...]:
        return ("time",) + tuple(f"fields/{name}/values" for name in planned)

    @staticmethod
    def _layout(f, lattice, frame_shapes, planned, scene_toml, title, version, parameters):
        f.attrs["title"] = title
        f.attrs["package"] = "pdfrac_jax"
        f.attrs["version"] = version
        f.attrs["units"] = (
            "SI (m, s, kg); energies per unit thickness (J/m) in 2D"
            if lattice.dim == 2
            else "SI (m, s, kg)"
        )
        f.attrs["completed"] = False
        f.attrs["status"] = "running"
        f.create_dataset("scene", data=scene_toml, dtype=h5py.string_dtype())
        g = write_grid(f, lattice)
        g.attrs["spacing"] = float(lattice.spacing)
        g.attrs["horizon"] = float(lattice.horizon)
        p = f.create_group("parameters")
        for name, (value, unit) in parameters.items():
            ds = p.create_dataset(name, data=value)
            ds.attrs["units"] = unit
        new_series(f, "time", np.float64, "s")
        f.create_group("fields")
        f.create_group("energies")
        if "energies" in frame_shapes:
            for key in ENERGY_NAMES:
                new_series(
                    f,
                    f"energies/{key}",
                    frame_shapes["energies"][key].dtype,
                    energy_units(lattice.dim),
                )
        for name, count in planned.items():
            spec = FIELDS[name]
            shape = frame_shapes[name].shape
            shape = file_shape(name, shape)
            values = new_series(
                f,
                f"fields/{name}/values",
                frame_shapes[name].dtype,
                spec.units,
                shape,
                spec.compress,
            )
            new_series(f, f"fields/{name}/time", np.float64, "s")
            for k in range(count):
                view = h5py.VirtualLayout(shape=(1,) + shape, dtype=values.dtype)
                view[0] = h5py.VirtualSource(".", values.name, shape=(count,) + shape)[k]
                f.create_virtual_dataset(f"frames/{name}/{k}", view, fillvalue=np.nan)

    def rows(self) -> tuple[int, ...]:
        """The number of frames written, per series (/time, then each field's values)."""
        return tuple(self.series[name].n for name in self.restart.series)

    def _truncate(self, rows) -> None:
        """Drop what was written after a restart point (its frames are recomputed)."""
        n_frames = rows[0]
        for name, n in zip(self.restart.series, rows, strict=True):
            self.series[name].truncate(n)
            if name.startswith("fields/"):
                self.series[name.replace("/values", "/time")].truncate(n)
        for name, series in self.series.items():
            if name.startswith(("energies/", "reactions/", "quasi_static/")):
                series.truncate(n_frames)
        self._mark_written()

    def _mark_written(self) -> None:
        """Record the rows flushed so far (root attribute `rows_written`, per series of
        the restart slots), then flush it: a reader trusts no row beyond it. A dataset's
        grown extent can reach the disk before its new row does (HDF5 evicts metadata
        when it likes, and a chunk holds several rows), and a kill between the two left
        a row of fill values that read as a frame."""
        self.file.attrs.modify("rows_written", np.asarray(self.rows(), np.int64))
        self.file.flush()

    def write_frame(self, t: float, frame: dict) -> None:
        series = self.series
        series["time"].append(t)
        for name, value in frame.items():
            if name == "energies":
                for key in ENERGY_NAMES:
                    series[f"energies/{key}"].append(value[key])
            elif name in ("reactions", "quasi_static"):
                for key, rows in value.items():
                    series[f"{name}/{key}"].append(rows)
            else:
                series[f"fields/{name}/values"].append(to_file_layout(name, value))
                series[f"fields/{name}/time"].append(t)
        self.file.flush()
        self._mark_written()  # the frame is durable from here on
        # The XDMF sidecar is rewritten whole: keep that off the per-frame path.
        if time.monotonic() - self._xdmf_written > 5.0:
            self.write_xdmf()

    def write_restart(self, state: dict) -> None:
        """A restart point at `state` (host arrays by State field name), after its frame."""
        self.restart.write(state, self.rows())

    def write_xdmf(self) -> None:
        write_xdmf(self.file, self.path, self.lattice)
        self._xdmf_written = time.monotonic()

    def close(self, *, completed: bool = False, status: str = "", attrs: dict | None = None):
        """Close the file and record the outcome (root attributes `completed`, `status`
        and `attrs`)."""
        if self.file is None:
            return
        f = self.file
        try:
            self.write_xdmf()
            f.attrs["completed"] = completed
            f.attrs["status"] = status or ("completed" if completed else "stopped")
            for k, v in (attrs or {}).items():
                f.attrs[k] = v
        finally:
            f.close()
            self.file = None

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if self.file is not None:
            self.close(completed=False, status=status_on_exit(exc))


def reaction_labels(sim) -> dict[str, list[str]]:
    """The attributes that name the reactions' motion axis: {"names", "kinds",
    "components"} (held axes as "xy"), one entry per prescribed motion, then one per
    rigid impactor (kind "impactor")."""
    discs = sim.impactors
    return dict(
        names=[m.name for m in sim.motions] + [d.name for d in discs],
        kinds=[m.kind for m in sim.motions] + ["impactor"] * len(discs),
        components=["".join(AXES[c] for c in m.components) for m in sim.motions]
        + ["".join(AXES[: sim.lattice.dim])] * len(discs),
    )


def condition_layout(sim) -> dict:
    """What the run file records of a Simulation's conditions (see H5Writer.create)."""
    no_fail = None
    if sim.no_fail is not None:
        no_fail = np.asarray(sim.no_fail.full_mask(sim.lattice.shape))
    return dict(motions=reaction_labels(sim), no_fail=no_fail)


def _condition_layout(f, conditions: dict, frame_shapes: dict) -> None:
    """/grid/no_fail (uint8 [ny, nx]) and /reactions/{force, displacement} [frame,
    n_motions, d] with the conditions' names, kinds and held axes as attributes."""
    if conditions.get("no_fail") is not None:
        ds = f["grid"].create_dataset("no_fail", data=grid_to_file(conditions["no_fail"]))
        ds.attrs["description"] = "1 on nodes of a no-fail region (their bonds never degrade)"
    if "reactions" not in frame_shapes:
        return
    g = f.create_group("reactions")
    for attr, labels in conditions["motions"].items():
        g.attrs[attr] = labels
    g.attrs["description"] = (
        "force: what each prescribed motion or impactor exerts on the body (N/m, per unit "
        "thickness); displacement: the mean displacement of its nodes, or of the "
        "impactor's centre (m); [frame, motion, axis]"
    )
    for key, shape in frame_shapes["reactions"].items():
        units = reaction_units(key, shape.shape[-1])  # [n_motions, d]
        new_series(f, f"reactions/{key}", shape.dtype, units, shape.shape)


def create_in_place(path: str, build, *, overwrite: bool = False, resumable: bool = True):
    """A new HDF5 file at `path`, laid out by build(file) under a temporary name and
    renamed into place only when that succeeded (a kill meanwhile leaves no half-made
    file under the name); returns what build returns. Refuses what `check_output` refuses."""
    check_output(path, overwrite=overwrite, resumable=resumable)
    folder, name = os.path.split(os.path.abspath(path))
    _remove_stale_partials(folder, name)
    partial = os.path.join(folder, f".{name}.{os.getpid()}.partial")
    f = open_run_file(partial, "w")
    try:
        result = build(f)
        os.replace(partial, path)
    except BaseException:
        f.close()
        with contextlib.suppress(OSError):
            os.remove(partial)
        raise
    return result


def _remove_stale_partials(folder: str, name: str) -> None:
    """Remove the half-made files of runs killed while creating `name` (their process
    is gone); a live process's file is left alone."""
    prefix = f".{name}."
    for entry in os.listdir(folder):
        if not (entry.startswith(prefix) and entry.endswith(".partial")):
            continue
        pid = entry[len(prefix) : -len(".partial")]
        if pid.isdigit() and not _alive(int(pid)):
            with contextlib.suppress(OSError):
                os.remove(os.path.join(folder, entry))


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def status_on_exit(exc: BaseException | None) -> str:
    """A file's status when its writer's `with` block ends before the run did: stopped
    (no error, a signal, or a run-time outcome such as a non-finite state) or failed,
    with the error's first line."""
    if exc is None:
        reason = "stopped"
    elif isinstance(exc, RunInterrupted):
        reason = str(exc)
    elif isinstance(exc, SimulationError):
        reason = f"stopped: {exc}"
    else:
        reason = f"failed: {type(exc).__name__}: {exc}"
    return reason.splitlines()[0][:500]
