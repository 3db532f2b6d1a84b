"""What a scene will cost, estimated from its numbers alone: refused or warned about
before anything is allocated or compiled."""

import math
import os
import warnings

import numpy as np

from .._device import device_memory_limit
from .._errors import SceneError
from .._lattice import grid_shape, half_offsets
from .._rows import ROW_MIN_OFFSETS, row_plan

# Peak memory of a run, fitted to the measured peak RSS of 200-step runs (README, "What
# a run needs": 5e3 to 9.4e5 nodes, m = 3 to 8, float32 and float64; within 15%): per
# node and half bond the state, lattice and step temporaries (bond strains, slopes,
# degradation factors on the padded grid, the scan's double buffer), as (bytes,
# multiples of the float size b); per unit the compilation of the step (see below).
BYTES_PER_BOND = (24.0, 3.0)
BYTES_PER_NODE = (0.0, 10.0)
COMPILE_BYTES_PER_OFFSET = 4.5 * 2**20
BASE_BYTES = 380 * 2**20  # Python, JAX and XLA themselves
# Compiling a step unrolls its half-offset loop below ROW_MIN_OFFSETS (seconds per half
# offset, measured: see the README); from there on a scan over rows unrolls a row's
# slots (`pdfrac bench --stencil`: 1.8 s at 9 slots, 2.6 s at 19, 7.8 s at 69; 3D
# m = 5, keyed by (a, b), 3.0 s at 9). A warning from this many half offsets on: each
# step costs ~n / 12 of the seed's m = 3.
COMPILE_S_PER_OFFSET = 0.11
COMPILE_S_ROWS = (1.0, 0.1)  # (s, s per slot)
WARN_OFFSETS = 100


def compile_units(ratio: float, dim: int) -> tuple[int, str]:
    """What compiling the step grows with: (half offsets, "offsets") unrolled, or (the
    slots of a row, "slots") on rows (`pdfrac_jax._rows`)."""
    n = offset_count(ratio, dim)
    if n < ROW_MIN_OFFSETS:
        return n, "offsets"
    if ratio <= 64:
        return len(row_plan(half_offsets(ratio, dim)).slots), "slots"
    return int(2 * ratio), "slots"  # a row's slots: the last component's values


def compile_seconds(ratio: float, dim: int) -> float:
    units, kind = compile_units(ratio, dim)
    if kind == "offsets":
        return COMPILE_S_PER_OFFSET * units
    return COMPILE_S_ROWS[0] + COMPILE_S_ROWS[1] * units


def memory_limit() -> tuple[int, str] | None:
    """(bytes a run may use, where they are): $PDFRAC_MEMORY_BYTES if set, else the
    smallest of the cgroup limit, the machine's available memory and, on an accelerator,
    what its allocator may hand out (the arrays live there); None if nothing says."""
    if os.environ.get("PDFRAC_MEMORY_BYTES"):
        return int(float(os.environ["PDFRAC_MEMORY_BYTES"])), "PDFRAC_MEMORY_BYTES allows"
    host = []
    try:
        with open("/sys/fs/cgroup/memory.max") as f:
            text = f.read().strip()
        if text.isdigit():
            host.append(int(text))
    except OSError:
        pass
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    host.append(int(line.split()[1]) * 1024)
    except OSError:
        pass
    limits = [(min(host), "this machine has available")] if host else []
    device = device_memory_limit()
    if device is not None:
        limits.append((device[0], f"the {device[1]} may allocate"))
    return min(limits) if limits else None


def available_memory() -> int | None:
    """Bytes a run may use (`memory_limit`), or None if nothing says."""
    limit = memory_limit()
    return None if limit is None else limit[0]


def offset_count(ratio: float, dim: int) -> int:
    """Half offsets of the stencil: exact up to m = 64, pi m^2 / 2 (2D) beyond."""
    if ratio <= 64:
        return len(half_offsets(ratio, dim))
    return int(math.pi * ratio**2 / 2) if dim == 2 else int(2 * math.pi * ratio**3 / 3)


def estimate(scene, itemsize: int) -> dict:
    """Nodes, half offsets, peak bytes and compile seconds of a scene's run."""
    h = scene.grid.spacing
    shape = grid_shape(scene.body.build(), h)
    nodes = math.prod(shape)
    ratio = scene.grid.horizon / h
    n_off = offset_count(ratio, len(shape))
    per_node = n_off * (BYTES_PER_BOND[0] + BYTES_PER_BOND[1] * itemsize)
    per_node += BYTES_PER_NODE[0] + BYTES_PER_NODE[1] * itemsize
    compiling = compile_bytes(ratio, len(shape))
    return dict(
        nodes=nodes,
        offsets=n_off,
        peak_bytes=BASE_BYTES + compiling + nodes * per_node,
        compile_bytes=compiling,
        compile_s=compile_seconds(ratio, len(shape)),
    )


def compile_bytes(ratio: float, dim: int) -> float:
    """Memory the step's compilation takes (B): per unit it unrolls."""
    return COMPILE_BYTES_PER_OFFSET * compile_units(ratio, dim)[0]


def estimate_size(scene) -> dict:
    """What a scene's run will need, from its numbers alone (nothing is built).

    Returns:
        A dict: nodes (of the grid), offsets (half offsets of the stencil), peak_bytes
        (estimated peak memory of `pdfrac run`, B; compile_bytes of it for compiling
        the step) and compile_s (estimated seconds to
        compile its step).
    """
    return estimate(scene, 8 if scene.precision == "float64" else 4)


def check_size(scene, dtype) -> dict:
    """Refuse a scene whose estimated peak memory exceeds what this machine has, and
    warn when its stencil is so wide that compiling the step takes minutes."""
    est = estimate(scene, np.dtype(dtype).itemsize)
    if est["offsets"] >= WARN_OFFSETS:
        ratio = scene.grid.horizon / scene.grid.spacing
        warnings.warn(
            f"grid.horizon / grid.spacing = {ratio:.3g} gives {est['offsets']} half offsets: "
            f"each step costs ~{est['offsets'] / offset_count(3.0, 2):.0f}x the seed's m = 3 "
            f"(compiling it about {est['compile_s']:.0f} s); m = 3 to 6 is usual.",
            stacklevel=3,
        )
    gib = 2**30
    limit = memory_limit()
    if limit is not None and est["peak_bytes"] > limit[0]:
        free, where = limit
        raise SceneError(
            f"this scene needs about {est['peak_bytes'] / gib:.1f} GiB ({est['nodes']:.3g} "
            f"nodes x {est['offsets']} half bonds), more than the {free / gib:.1f} GiB "
            f"{where}; use a larger grid.spacing or a smaller body (or set "
            "PDFRAC_MEMORY_BYTES to what a run may use if the estimate is wrong for your machine)."
        )
    return est
