"""The run file's layout conventions (file <-> solver arrays, HDF5 version, suffixes) and
the output checks made before a run starts."""

import os

import h5py
import numpy as np

from .._errors import RunFileError
from .._fields import FIELDS

# The oldest file format, objects upgraded only where they need it (the virtual datasets;
# ParaView 5.11's HDF5 1.10.8 reads them). Not SWMR: SWMR needs the 1.10 superblock, whose
# "open for writing" flag stays set after a kill, and then no reader but a SWMR reader and
# no writer can open the file until `h5clear` resets it. A killed file in this format
# opens everywhere with the frames of its last flush.
LIBVER = ("earliest", "v110")
RUN_SUFFIXES = (".h5", ".hdf5")


def to_file_layout(name: str, value: np.ndarray) -> np.ndarray:
    """One frame of a field, solver layout [(d,) nx, ny(, nz)] -> file layout [(nz,) ny,
    nx(, d)]: the grid's axes reversed (row = y, column = x), vector components last."""
    value = np.asarray(value)
    if FIELDS[name].vector:
        value = np.moveaxis(value, 0, -1)
        value = value.transpose(tuple(range(value.ndim - 2, -1, -1)) + (value.ndim - 1,))
    else:
        value = value.transpose()
    # A contiguous copy first: h5py writes a transposed view 5x slower (0.83 vs 0.16 ms
    # for one paper-grid damage frame).
    return np.ascontiguousarray(value)


def from_file_layout(name: str, values: np.ndarray) -> np.ndarray:
    """Frames of a field, file layout [frame, (nz,) ny, nx(, d)] -> [frame, (d,) nx, ny(,
    nz)]."""
    if FIELDS[name].vector:
        grid = values.ndim - 2
        order = (0, values.ndim - 1) + tuple(range(grid, 0, -1))
    else:
        order = (0,) + tuple(range(values.ndim - 1, 0, -1))
    return values.transpose(order)


def file_shape(name: str, shape: tuple[int, ...]) -> tuple[int, ...]:
    """The file's shape of one frame of a field whose solver shape is `shape`."""
    return shape[1:][::-1] + shape[:1] if FIELDS[name].vector else shape[::-1]


def grid_to_file(mask: np.ndarray) -> np.ndarray:
    """A node mask [nx, ny(, nz)] as the file stores it, uint8 [(nz,) ny, nx]."""
    return np.asarray(mask).T.astype(np.uint8)


def write_grid(f: h5py.File, lattice) -> h5py.Group:
    """/grid: the node coordinates x, y (, z) (m) and the material mask."""
    g = f.create_group("grid")
    for name, data in zip("xyz", lattice.coordinates(), strict=False):
        g.create_dataset(name, data=data).attrs["units"] = "m"
    g.create_dataset("material", data=grid_to_file(lattice.material))
    return g


def file_to_grid(stored: np.ndarray) -> np.ndarray:
    """A node mask as the file stores it -> bool [nx, ny(, nz)]."""
    return np.asarray(stored).T.astype(bool)


def check_output(
    path: str, *, overwrite: bool = False, resume: bool = False, resumable: bool = True
) -> None:
    """Refuse, in one line, an output the run must not or cannot write (before any work).

    A run file ends in .h5 or .hdf5 (so it is never a scene file), lives in an existing
    folder, and replaces an existing file only when `overwrite` and that file is itself
    an HDF5 file; with `resume` it must exist.
    """
    if not str(path).endswith(RUN_SUFFIXES):
        raise RunFileError(
            f"output {path!r} does not end in .h5 or .hdf5; name the HDF5 run file, e.g. run.h5."
        )
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise RunFileError(f"output {path!r}: the folder {folder!r} does not exist; create it.")
    if os.path.isdir(path):
        raise RunFileError(f"output {path!r} is a folder; give a file name such as run.h5.")
    if resume:
        if not os.path.exists(path):
            raise RunFileError(f"--resume {path!r}: no such file.")
        if not h5py.is_hdf5(path):
            raise RunFileError(f"--resume {path!r} is not an HDF5 run file.")
        return
    if not os.access(folder, os.W_OK):
        raise RunFileError(f"output {path!r}: the folder {folder!r} is not writable.")
    if os.path.exists(path):
        if not overwrite:
            again = f"--resume {path} to continue it, " if resumable else ""
            raise RunFileError(
                f"output {path!r} exists; pass --overwrite (overwrite=True) to replace it, "
                f"{again}or choose another name."
            )
        if not h5py.is_hdf5(path):
            raise RunFileError(
                f"output {path!r} exists and is not an HDF5 run file; it is never replaced."
            )
        open_run_file(path, "r+").close()  # refuses a file another process is writing


def open_run_file(path: str, mode: str) -> h5py.File:
    try:
        return h5py.File(path, mode, libver=LIBVER)
    except OSError as exc:
        text = str(exc)
        if "lock" in text:
            reason = "it is open in another program (HDF5 file lock); close that first"
        elif "ermission" in text:
            reason = "permission denied"
        else:
            reason = text.split("(")[0].strip() or "cannot be opened"
        raise RunFileError(f"run file {path!r}: {reason}.") from None


def new_series(f, name, dtype, units, shape=(), compress=False):
    """An extensible dataset with one row per frame."""
    ds = f.create_dataset(
        name,
        shape=(0,) + tuple(shape),
        maxshape=(None,) + tuple(shape),
        dtype=dtype,
        chunks=(1 if shape else 256,) + tuple(shape),
        **(dict(compression="gzip", compression_opts=1, shuffle=True) if compress else {}),
    )
    ds.attrs["units"] = units
    return ds


class Series:
    """An extensible dataset appended to one row at a time, through h5py's low-level
    calls: the high-level resize, item assignment and group lookups cost ~25 calls of
    50-100 us per frame (0.9 s of the paper run's 200 frames); these take ~15 us."""

    def __init__(self, ds: h5py.Dataset):
        self.ds = ds
        self.n = ds.shape[0]
        self.row_shape = ds.shape[1:]
        self.memory = h5py.h5s.create_simple((1,) + self.row_shape)

    def append(self, row) -> None:
        row = np.ascontiguousarray(
            np.asarray(row, dtype=self.ds.dtype).reshape((1,) + self.row_shape)
        )
        self.ds.id.set_extent((self.n + 1,) + self.row_shape)
        space = self.ds.id.get_space()
        space.select_hyperslab((self.n,) + (0,) * len(self.row_shape), (1,) + self.row_shape)
        self.ds.id.write(self.memory, space, row)
        self.n += 1

    def truncate(self, n: int) -> None:
        self.ds.resize(n, axis=0)
        self.n = n
