"""A sweep file read back: whole, or one member at a time as a run file's RunData
(the layout is in `_file.py`)."""

import dataclasses
import os

import h5py
import numpy as np

from .._errors import RunFileError
from .._runfile import RunData
from .._runfile._layout import from_file_layout, open_run_file
from .._runfile._reader import reactions_by_name, read_reaction_table
from ._file import FORMAT


@dataclasses.dataclass(frozen=True)
class SweepData:
    """A sweep file read back: parameters {key: [n_members]} with units, member scenes,
    status, finite and nonfinite_step per member, frame times (s) and steps, energies
    {name: [n_members, n_frames]} (J/m in 2D, J in 3D), field_times {name: [n_saved]}
    (s), the summary table {column: [n_members]}, node coordinates x, y (and z in 3D)
    (m), the file's outcome, and with prescribed motion the reactions {"force",
    "displacement": [n_members, n_frames, n_motions, d], "names", "kinds",
    "components"}; scene_toml: the base scene's TOML
    ("" for members made in Python)."""

    path: str
    x: np.ndarray
    y: np.ndarray
    parameters: dict
    units: dict
    scenes: list
    status: list
    finite: np.ndarray
    nonfinite_step: np.ndarray
    times: np.ndarray
    steps: np.ndarray
    energies: dict
    field_times: dict
    summary: dict
    completed: bool
    file_status: str
    reactions: dict = dataclasses.field(default_factory=dict)
    scene_toml: str = ""
    z: np.ndarray | None = None

    @property
    def n_members(self) -> int:
        return len(self.status)

    def field(self, name: str, member: int) -> np.ndarray:
        """Field `name` of one member over its saved frames, in the solver's layout."""
        with _open(self.path) as f:
            return from_file_layout(name, f[f"fields/{name}/values"][member])

    def member_run(self, member: int, fields: tuple[str, ...] | None = None) -> RunData:
        """Member i as a run file's RunData (for `pdfrac_jax.analysis.analyse`)."""
        names = tuple(self.field_times) if fields is None else fields
        return RunData(
            x=self.x,
            y=self.y,
            z=self.z,
            scene_toml=self.scenes[member],
            times=self.times,
            energies={k: v[member] for k, v in self.energies.items()},
            field_times={k: self.field_times[k] for k in names},
            fields={k: self.field(k, member) for k in names},
            completed=self.status[member] == "completed",
            status=self.status[member],
            reactions=reactions_by_name(self.reactions, member),
        )


def _open(path: str) -> h5py.File:
    if not os.path.isfile(path) or not h5py.is_hdf5(path):
        raise RunFileError(f"sweep file {path!r} is missing or not an HDF5 file.")
    f = open_run_file(path, "r")
    if f.attrs.get("format") != FORMAT:
        f.close()
        raise RunFileError(f"{path!r} is an HDF5 file but not a pdfrac sweep file.")
    return f


def _text(values) -> list[str]:
    return [v.decode() if isinstance(v, bytes) else str(v) for v in values]


def read_sweep(path: str) -> SweepData:
    """Read a sweep file written by `solve_sweep(..., output=path)` or `pdfrac sweep`
    (fields stay in the file: `SweepData.field` and `member_run` read them)."""
    with _open(path) as f:
        m = f["members"]
        keys = list(_text(f.attrs["keys"]))
        parameters, units = {}, {}
        for key in keys:
            values = m[key][:]
            parameters[key] = np.asarray(_text(values)) if values.dtype.kind in "OS" else values
            units[key] = str(m[key].attrs.get("units", ""))
        summary = {}
        if "summary" in f:
            for name, ds in f["summary"].items():
                values = ds[:]
                summary[name] = np.asarray(_text(values)) if values.dtype.kind in "OS" else values
        return SweepData(
            path=path,
            x=f["grid/x"][:],
            y=f["grid/y"][:],
            parameters=parameters,
            units=units,
            scenes=_text(m["scene"][:]),
            status=_text(m["status"][:]),
            finite=m["finite"][:],
            nonfinite_step=m["nonfinite_step"][:],
            times=f["time"][:],
            steps=f["steps"][:],
            energies={k: v[:] for k, v in f["energies"].items()},
            field_times={k: f[f"fields/{k}/time"][:] for k in f["fields"]},
            summary=summary,
            completed=bool(f.attrs.get("completed", False)),
            file_status=str(f.attrs.get("status", "")),
            reactions=read_reaction_table(f),
            scene_toml=_text([f["scene"][()]])[0],
            z=f["grid/z"][:] if "grid/z" in f else None,
        )
