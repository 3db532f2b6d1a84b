"""Reading a run file back (also one left by a killed run)."""

import dataclasses
import os

import h5py
import numpy as np

from .._errors import RunFileError
from ._layout import file_to_grid, from_file_layout, open_run_file
from ._restart import RestartSlots


@dataclasses.dataclass(frozen=True)
class RunData:
    """A run file read back: node coordinates x, y (and z in 3D, else None) (m), the
    scene's TOML text, the frame times (s), energies {name: [n_frames]} (J/m in 2D, J in
    3D), per field its times and values in the solver's layout ([frame, (d,) nx, ny(,
    nz)]), and whether the run completed (else `status` says how it stopped). With
    prescribed motion, reactions {name: {"force": [n_frames, d] (N/m in 2D, N in 3D),
    "displacement": [n_frames, d] (m), "kind", "components"}} at the frame times; with
    no-fail regions their node mask no_fail [nx, ny(, nz)]. A quasi-static run
    (scheme "quasi_static") has load times for frame times and the solver's record per
    load time in quasi_static {newton_steps, rounds, broken, unstable, converged,
    relaxation_iterations: [n_frames]}."""

    x: np.ndarray
    y: np.ndarray
    scene_toml: str
    times: np.ndarray
    energies: dict
    field_times: dict
    fields: dict
    completed: bool = True
    status: str = "completed"
    reactions: dict = dataclasses.field(default_factory=dict)
    no_fail: np.ndarray | None = None
    scheme: str = "dynamic"
    quasi_static: dict = dataclasses.field(default_factory=dict)
    z: np.ndarray | None = None


def read_run(path: str) -> RunData:
    """Read a run file written by `solve(..., output=path)` or `pdfrac run`.

    Arguments:
        path: the HDF5 file (also one left by a killed run: it holds the frames flushed
            before the kill).

    Returns:
        RunData with every field and energy series written so far.

    Raises:
        RunFileError: the file is missing or is not a run file.
    """
    with _open_run(path) as f:
        fields, field_times = {}, {}
        written = rows_written(f)
        n_frames = min(f["time"].shape[0], written.get("time", np.inf))
        for name, group in f["fields"].items():
            n = min(
                group["values"].shape[0],
                group["time"].shape[0],
                written.get(f"fields/{name}/values", np.inf),
            )
            n = _readable_rows(group["values"], n)
            fields[name] = from_file_layout(name, group["values"][:n])
            field_times[name] = group["time"][:n]
        return RunData(
            x=f["grid/x"][:],
            y=f["grid/y"][:],
            z=f["grid/z"][:] if "grid/z" in f else None,
            scene_toml=_scene_toml(f),
            times=f["time"][:n_frames],
            energies={k: v[:n_frames] for k, v in f["energies"].items()},
            field_times=field_times,
            fields=fields,
            completed=bool(f.attrs.get("completed", True)),
            status=str(f.attrs.get("status", "completed")),
            reactions=reactions_by_name(read_reaction_table(f, slice(n_frames))),
            no_fail=file_to_grid(f["grid/no_fail"][:]) if "grid/no_fail" in f else None,
            scheme=str(f.attrs.get("scheme", "dynamic")),
            quasi_static={k: v[:n_frames] for k, v in f.get("quasi_static", {}).items()},
        )


def rows_written(f: h5py.File) -> dict[str, int]:
    """{series: rows flushed} from the writer's root attribute `rows_written` (the
    restart slots' series order); {} for a file written before it, read by extents."""
    if "rows_written" not in f.attrs:
        return {}
    names = RestartSlots(f).series
    return dict(zip(names, (int(n) for n in f.attrs["rows_written"]), strict=True))


def _readable_rows(ds: h5py.Dataset, n: int) -> int:
    """How many of the first n rows of a field can be read: a kill between growing a
    dataset and the frame's flush can leave its newest row's extent on disk without its
    chunk (HDF5 evicts metadata when it likes), and that row was never written."""
    while n > 0:
        try:
            ds[n - 1]
            return n
        except OSError:
            n -= 1
    return n


def read_reaction_table(f: h5py.File, rows=slice(None)) -> dict:
    """/reactions of a run or sweep file: {"force", "displacement" (rows of the frame
    axis, the first axis of a run file's, the second of a sweep file's), "names",
    "kinds", "components"}; {} without prescribed motion."""
    if "reactions" not in f:
        return {}
    g = f["reactions"]
    table = {key: g[key][rows] for key in ("force", "displacement")}
    for attr in ("names", "kinds", "components"):
        table[attr] = [x.decode() if isinstance(x, bytes) else str(x) for x in g.attrs[attr]]
    return table


def reactions_by_name(table: dict, member: int | None = None) -> dict:
    """{name: {force [n_frames, d], displacement, kind, components}} from the reaction
    datasets (a sweep's with a member axis: take `member`)."""
    if not table:
        return {}
    force, displacement = table["force"], table["displacement"]
    if member is not None:
        force, displacement = force[member], displacement[member]
    return {
        name: dict(
            force=force[:, i],
            displacement=displacement[:, i],
            kind=table["kinds"][i],
            components=table["components"][i],
        )
        for i, name in enumerate(table["names"])
    }


def read_scene_toml(path: str) -> str:
    """The scene TOML text of a run file, without reading its frames."""
    with _open_run(path) as f:
        return _scene_toml(f)


def _open_run(path: str) -> h5py.File:
    if not os.path.isfile(path) or not h5py.is_hdf5(path):
        raise RunFileError(f"run file {path!r} is missing or not an HDF5 file.")
    f = open_run_file(path, "r")
    if "fields" not in f or "time" not in f:
        f.close()
        raise RunFileError(f"{path!r} is an HDF5 file but not a pdfrac run file.")
    return f


def _scene_toml(f: h5py.File) -> str:
    scene = f["scene"][()]
    return scene.decode() if isinstance(scene, bytes) else str(scene)
