"""The run file: HDF5 (h5py) with units attributes, the scene as TOML text, an XDMF sidecar.

The writer and the reader side by side, both driven by the field registry (`_fields`).

Layout (2D arrays are stored row = y, column = x, so that ParaView and image tools show
the plate the right way up; vectors carry their components last):
  /                       attrs: title, package, version, units
  /scene                  TOML text of the scene
  /grid/x, /grid/y        node coordinates (m); /grid/material (node mask)
  /parameters/*           dt, dt_limit, C_plus, r_c, ... (scalars with units)
  /time                   [n_frames] (s)
  /fields/<name>/values   [n_saved, ny, nx(, 2)] with attrs units (damage gzip-compressed)
  /fields/<name>/time     [n_saved] (s): each field has its own save schedule
  /energies/<name>        [n_frames] (J/m: per unit thickness in 2D)
"""

import dataclasses
import os
import time
from xml.sax.saxutils import escape

import h5py
import numpy as np

from ._fields import ENERGY_NAMES, ENERGY_UNITS, FIELDS


def _to_file_layout(name: str, value: np.ndarray) -> np.ndarray:
    """One frame of a field, solver layout [(d,) nx, ny] -> file layout [ny, nx(, d)]."""
    value = np.asarray(value)
    if FIELDS[name].vector:
        value = np.moveaxis(value, 0, -1).swapaxes(0, 1)
    else:
        value = value.swapaxes(0, 1)
    # A contiguous copy first: h5py writes a transposed view 5x slower (0.83 vs 0.16 ms
    # for one paper-grid damage frame).
    return np.ascontiguousarray(value)


def _from_file_layout(name: str, values: np.ndarray) -> np.ndarray:
    """Frames of a field, file layout [frame, ny, nx(, d)] -> [frame, (d,) nx, ny]."""
    if FIELDS[name].vector:
        return np.moveaxis(values, -1, 1).swapaxes(-1, -2)
    return values.swapaxes(-1, -2)


class H5Writer:
    """Appends frames to an HDF5 file as they come.

    Field values are written frame by frame; the small series (/time, the fields' times,
    the energies) are queued and written with the XDMF sidecar, at most every 10 s and at
    close: per frame they were ~15 h5py calls, most of a damage frame's 3 ms of writing.
    """

    def __init__(
        self,
        path: str,
        *,
        scene_toml: str,
        title: str,
        version: str,
        lattice,
        parameters: dict[str, tuple[float, str]],
    ):
        if lattice.dim != 2:
            raise NotImplementedError("HDF5 output is written for 2D scenes only.")
        self.path = path
        self.file = h5py.File(path, "w")
        self.lattice = lattice
        f = self.file
        f.attrs["title"] = title
        f.attrs["package"] = "pdfrac_jax"
        f.attrs["version"] = version
        f.attrs["units"] = "SI (m, s, kg); energies per unit thickness (J/m) in 2D"
        f.create_dataset("scene", data=scene_toml)
        x, y = lattice.coordinates()
        g = f.create_group("grid")
        for name, data in (("x", x), ("y", y)):
            ds = g.create_dataset(name, data=data)
            ds.attrs["units"] = "m"
        g.create_dataset("material", data=np.asarray(lattice.material).T.astype(np.uint8))
        g.attrs["spacing"] = float(lattice.spacing)
        g.attrs["horizon"] = float(lattice.horizon)
        p = f.create_group("parameters")
        for name, (value, unit) in parameters.items():
            ds = p.create_dataset(name, data=value)
            ds.attrs["units"] = unit
        ds = f.create_dataset("time", shape=(0,), maxshape=(None,), dtype="f8")
        ds.attrs["units"] = "s"
        f.create_group("fields")
        f.create_group("energies")
        self.n_frames = 0
        self._xdmf_written = -np.inf
        self._series: dict[str, tuple[list, str]] = {}  # path -> (values not yet written, units)
        f.flush()

    def _queue(self, path: str, value, units: str) -> None:
        self._series.setdefault(path, ([], units))[0].append(value)

    def _write_series(self) -> None:
        for path, (values, units) in self._series.items():
            if values:
                self._extend(self.file, path, np.asarray(values), units, chunk_rows=256)
                values.clear()
        self.file.flush()

    @staticmethod
    def _extend(parent, name, rows, units, chunk_rows=1, compress=False):
        """Append `rows` (leading axis: one entry per frame) to an extensible dataset,
        created on first use with its units."""
        rows = np.asarray(rows)
        shape = rows.shape[1:]
        if name not in parent:
            ds = parent.create_dataset(
                name,
                shape=(0,) + shape,
                maxshape=(None,) + shape,
                dtype=rows.dtype,
                chunks=(chunk_rows,) + shape,
                **(dict(compression="gzip", compression_opts=1, shuffle=True) if compress else {}),
            )
            ds.attrs["units"] = units
        ds = parent[name]
        n = ds.shape[0]
        ds.resize(n + len(rows), axis=0)
        ds[n:] = rows

    def write_frame(self, t: float, frame: dict) -> None:
        self._queue("time", t, "s")
        for name, value in frame.items():
            if name == "energies":
                for key in ENERGY_NAMES:
                    self._queue(f"energies/{key}", value[key], ENERGY_UNITS)
            else:
                group = self.file["fields"].require_group(name)
                self._extend(
                    group,
                    "values",
                    _to_file_layout(name, value)[None],
                    FIELDS[name].units,
                    compress=FIELDS[name].compress,
                )
                self._queue(f"fields/{name}/time", t, "s")
        self.n_frames += 1
        # The XDMF sidecar is rewritten whole: keep that off the per-frame path.
        if time.monotonic() - self._xdmf_written > 10.0:
            self.write_xdmf()

    def write_xdmf(self) -> None:
        """Sidecar `<file stem>.xdmf` describing every frame on a 2D co-rectilinear mesh
        (after writing the queued series, so file and sidecar agree)."""
        self._write_series()
        nx, ny = self.lattice.shape
        h = float(self.lattice.spacing)
        x0, y0 = (o + 0.5 * h for o in self.lattice.origin)
        name = escape(os.path.basename(self.path))
        times = self.file["time"][:]
        field_times = {k: g["time"][:] for k, g in self.file["fields"].items()}
        grids = []
        for t in times:
            attrs = []
            for field, ftimes in field_times.items():
                hits = np.flatnonzero(ftimes == t)
                if not hits.size:
                    continue
                i = int(hits[0])
                ds = self.file["fields"][field]["values"]
                vector = FIELDS[field].vector
                dims = f"{ny} {nx} 2" if vector else f"{ny} {nx}"
                full = f"{ds.shape[0]} {dims}"
                start = f"{i} 0 0 0" if vector else f"{i} 0 0"
                stride = "1 1 1 1" if vector else "1 1 1"
                count = f"1 {dims}"
                attrs.append(
                    f'<Attribute Name="{field}" AttributeType="{"Vector" if vector else "Scalar"}"'
                    f' Center="Node"><DataItem ItemType="HyperSlab" Dimensions="{dims}">'
                    f'<DataItem Dimensions="3 {ds.ndim}">{start} {stride} {count}</DataItem>'
                    f'<DataItem Dimensions="{full}" NumberType="Float" '
                    f'Precision="{ds.dtype.itemsize}" Format="HDF">{name}:/fields/{field}/values'
                    "</DataItem></DataItem></Attribute>"
                )
            grids.append(
                f'<Grid Name="t{t:.9g}" GridType="Uniform"><Time Value="{t:.9g}"/>'
                f'<Topology TopologyType="2DCoRectMesh" Dimensions="{ny} {nx}"/>'
                '<Geometry GeometryType="ORIGIN_DXDY">'
                f'<DataItem Dimensions="2" Format="XML">{y0:.9g} {x0:.9g}</DataItem>'
                f'<DataItem Dimensions="2" Format="XML">{h:.9g} {h:.9g}</DataItem>'
                "</Geometry>" + "".join(attrs) + "</Grid>"
            )
        text = (
            '<?xml version="1.0" ?>\n<Xdmf Version="3.0"><Domain>'
            '<Grid Name="frames" GridType="Collection" CollectionType="Temporal">\n'
            + "\n".join(grids)
            + "\n</Grid></Domain></Xdmf>\n"
        )
        with open(os.path.splitext(self.path)[0] + ".xdmf", "w") as fh:
            fh.write(text)
        self._xdmf_written = time.monotonic()

    def close(self, attrs: dict | None = None) -> None:
        if self.file:
            self.write_xdmf()
            for k, v in (attrs or {}).items():
                self.file.attrs[k] = v
            self.file.close()
            self.file = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


@dataclasses.dataclass(frozen=True)
class RunData:
    """A run file read back: node coordinates x, y (m), the scene's TOML text, the frame
    times (s), energies {name: [n_frames]} (J/m), and per field its times and values in
    the solver's layout ([frame, (d,) nx, ny])."""

    x: np.ndarray
    y: np.ndarray
    scene_toml: str
    times: np.ndarray
    energies: dict
    field_times: dict
    fields: dict


def read_run(path: str) -> RunData:
    """Read a run file written by `solve(..., output=path)` or `pdfrac run`.

    Arguments:
        path: the HDF5 file.

    Returns:
        RunData with every field and energy series.
    """
    with h5py.File(path, "r") as f:
        fields, field_times = {}, {}
        for name, group in f["fields"].items():
            fields[name] = _from_file_layout(name, group["values"][:])
            field_times[name] = group["time"][:]
        scene = f["scene"][()]
        return RunData(
            x=f["grid/x"][:],
            y=f["grid/y"][:],
            scene_toml=scene.decode() if isinstance(scene, bytes) else str(scene),
            times=f["time"][:],
            energies={k: v[:] for k, v in f["energies"].items()},
            field_times=field_times,
            fields=fields,
        )
