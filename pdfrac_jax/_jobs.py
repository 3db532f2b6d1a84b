"""Scene-level jobs behind the CLI: run a scene to a file, and describe what a run costs."""

import time as _time

import jax
import numpy as np

from ._cost import run_pieces
from ._driver import Setup, Solution, solve
from ._model import kernel
from ._stepper import advance
from .scene import Scene, estimate_size


def run_scene(
    scene: Scene | Setup,
    output: str | None = None,
    *,
    progress: bool = False,
    overwrite: bool = False,
    resume: bool = False,
    restart_every: float | None = 30.0,
    devices=None,
) -> Solution:
    """Build and run a scene; with `output`, frames stream to HDF5 (+ XDMF) as they come.

    Arguments:
        scene: a Scene (built here) or an already built Setup.
        output: the HDF5 run file, or None to keep the frames in memory only.
        progress: print a progress line to stderr.
        overwrite, resume, restart_every, devices: see `solve`.

    Returns:
        The Solution (frames kept in memory only when there is no output file).
    """
    setup = scene.build() if isinstance(scene, Scene) else scene
    return solve(
        setup,
        output=output,
        progress=progress,
        overwrite=overwrite,
        resume=resume,
        restart_every=restart_every,
        devices=devices,
    )


def describe(scene: Scene | Setup, *, timing_steps: int = 20) -> dict:
    """Size, memory, time step and (if timing_steps > 0) a measured run-time estimate.

    Returns:
        A dict: title, grid, nodes, bonds (unordered, intact at t = 0), offsets,
        horizon_ratio, kernel_max (1/m^3), state_bytes, static_bytes, bytes_per_node,
        dt, dt_limit (s), n_steps; for a Scene the estimates made before building
        (estimated_peak_bytes of `pdfrac run`, estimated_compile_s of its step); with
        timing: compile_s, ms_per_step, estimated_run_s, and pieces: what the step
        program contains and what each piece of the run costs (`_cost.run_pieces`).
    """
    estimate = estimate_size(scene) if isinstance(scene, Scene) else None
    setup = scene.build() if isinstance(scene, Scene) else scene
    sim, state = setup.simulation, setup.state
    lattice = sim.lattice
    state_bytes = sum(x.nbytes for x in jax.tree_util.tree_leaves(state))
    static_bytes = sum(x.nbytes for x in jax.tree_util.tree_leaves(sim))
    out = dict(
        title=setup.scene.title if setup.scene is not None else "",
        grid=lattice.shape,
        nodes=int(np.sum(np.asarray(lattice.material))),
        bonds=int(np.sum(np.asarray(lattice.intact0))),
        offsets=len(lattice.offsets),
        horizon_ratio=float(lattice.horizon / lattice.spacing),
        kernel_max=float(kernel(sim.model, lattice).max()),
        state_bytes=state_bytes,
        static_bytes=static_bytes,
        bytes_per_node=(state_bytes + static_bytes) / lattice.n_nodes,
        dt=setup.dt,
        dt_limit=setup.dt_limit,
        n_steps=setup.n_steps,
    )
    if estimate is not None:
        out["estimated_peak_bytes"] = estimate["peak_bytes"]
        out["estimated_compile_s"] = estimate["compile_s"]
    if timing_steps > 0:
        t0 = _time.perf_counter()
        state = jax.block_until_ready(advance(sim, state, timing_steps))
        out["compile_s"] = _time.perf_counter() - t0
        t0 = _time.perf_counter()
        jax.block_until_ready(advance(sim, state, timing_steps))
        per_step = (_time.perf_counter() - t0) / timing_steps
        out["ms_per_step"] = 1e3 * per_step
        out["estimated_run_s"] = per_step * setup.n_steps + out["compile_s"]
        out["pieces"] = run_pieces(setup, steps=timing_steps)
    return out
