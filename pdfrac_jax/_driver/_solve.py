"""The driver: a Setup run in chunks of jit-compiled steps between save points, with checks."""

import contextlib
import dataclasses
import functools
from collections.abc import Callable

import jax

from .._errors import RunFileError, SceneError
from .._runfile import H5Writer, condition_layout
from .._sharding import advance_sharded, check_grid_split, device_list, grid_mesh, place_on_grid
from .._state import State
from .._stepper import advance
from .._version import __version__
from ._frames import _frame
from ._loop import host_state, run_chunks
from ._saveat import SaveAt
from ._setup import Setup
from ._signals import stop_on_signals
from ._solution import Solution


def solve(
    setup: Setup,
    *,
    state: State | None = None,
    n_steps: int | None = None,
    saveat: SaveAt | None = None,
    energy_tolerance: float | None = None,
    check_every: int | None = None,
    on_frame: Callable[[float, dict], None] | None = None,
    output: str | None = None,
    overwrite: bool = False,
    resume: bool = False,
    restart_every: float | None = 30.0,
    progress: bool | Callable = False,
    keep_frames: bool | None = None,
    devices=None,
) -> Solution:
    """Run a Setup: the one entry point from a built scene to its result.

    Steps run in jit-compiled `lax.scan` chunks of at most `check_every` steps, cut at
    every save step; each chunk is queued before the previous chunk's frame is written.

    Arguments:
        setup: what to run (`Scene.build()` or `Setup.from_simulation`).
        state, n_steps, saveat, energy_tolerance, check_every: override the Setup's
            (saveat.steps count from the start state; energy_tolerance 0 disables the
            energy check).
        on_frame: called as on_frame(t, frame) with each frame on the host (t in s).
        output: an HDF5 run file (.h5) to stream the frames to (+ an XDMF sidecar);
            every frame is flushed as it is written.
        overwrite: replace an existing run file `output` (never any other file).
        resume: continue the interrupted run in `output` from its newest restart point
            (the same Setup: the result is bit-identical to an uninterrupted run).
        restart_every: wall-clock seconds between restart points in `output` (the full
            state at a chunk boundary; None: only at the start and when interrupted).
        progress: print a progress line to stderr (or a callable(step, n_steps, t)).
        keep_frames: keep the frames in the Solution (default: unless `output`).
        devices: split the grid along x over these devices (a count or a list of jax
            devices; default one): `shard_map` over slabs with a halo exchange per
            step. u, v and the bonds are bit-identical to one device's; the energy sums
            may differ in the last bits (summation order).

    Returns:
        A Solution with the saved frames (of this call), the final state and timings.

    Raises:
        SimulationError: the state or its energies became non-finite (naming the first
            bad step and its time), or |residual| exceeded energy_tolerance x (K + E +
            D + |W_ext|), the signature of an unstable time step; checked at every frame
            with energies and otherwise every `check_every` steps.
        RunInterrupted: SIGINT or SIGTERM arrived; the run stopped at the next chunk
            boundary, with a restart point in `output`.
        RunFileError: `output` exists (without overwrite), cannot be written, or holds
            nothing to resume.

    The caller's state is left intact (no buffers are donated: a chunk's start state is
    kept to locate a non-finite step exactly by re-running that chunk).
    """
    if setup.load_times is not None:
        raise SceneError(
            "solve: this Setup is quasi-static (time.scheme = 'quasi_static'): solve it with "
            "pdfrac_jax.quasi_static(setup), or make its scene's time.scheme 'dynamic'."
        )
    sim = setup.simulation
    state = setup.state if state is None else state
    n_steps = setup.n_steps if n_steps is None else n_steps
    saveat = setup.saveat if saveat is None else saveat
    energy_tolerance = setup.energy_tolerance if energy_tolerance is None else energy_tolerance
    check_every = setup.check_every if check_every is None else check_every
    keep_frames = output is None if keep_frames is None else keep_frames
    advance_steps = advance
    if devices is not None and len(device_list(devices)) > 1:
        mesh = grid_mesh(devices)
        check_grid_split(sim.lattice, mesh.devices.size)  # before any file or compile
        shape = sim.lattice.shape
        sim, state = place_on_grid(sim, mesh, shape), place_on_grid(state, mesh, shape)
        advance_steps = functools.partial(advance_sharded, mesh=mesh)
    if resume and output is None:
        raise ValueError("solve(resume=True) needs the run file to continue: output=PATH.")
    done, writer = 0, None
    if output is not None:  # H5Writer.create / reopen refuse a bad output first
        if resume:
            writer, saved = H5Writer.reopen(output, lattice=sim.lattice)
            start_step = int(state.step)
            state = state_from_host(saved, state, output)
            if advance_steps is not advance:
                state = place_on_grid(state, mesh, shape)
            done = int(state.step) - start_step
        else:
            writer = _create_writer(setup, output, state, saveat, n_steps, overwrite)
    with writer or contextlib.nullcontext(), stop_on_signals() as stop:
        solution = run_chunks(
            sim,
            state,
            n_steps,
            saveat,
            on_frame,
            energy_tolerance,
            check_every,
            progress,
            keep_frames,
            writer=writer,
            done=done,
            stop=stop,
            restart_every=restart_every,
            advance_steps=advance_steps,
        )
        if writer is not None:
            timings = dict(
                wall_time_s=solution.wall_time,
                compile_time_s=solution.compile_time,
                n_steps=n_steps,
            )
            writer.close(completed=True, attrs=timings)
    return solution


def state_from_host(saved: dict, like: State, path: str) -> State:
    """A State from a restart point, checked against the Setup's (shapes and dtypes)."""
    values = {}
    for f in dataclasses.fields(like):
        expected = getattr(like, f.name)
        if expected is None:
            values[f.name] = None
            continue
        value = saved.get(f.name)
        if value is None or value.shape != expected.shape or value.dtype != expected.dtype:
            got = "nothing" if value is None else f"{value.dtype}{list(value.shape)}"
            raise RunFileError(
                f"--resume {path!r}: its restart state {f.name} is {got}, the run expects "
                f"{expected.dtype}{list(expected.shape)}; resume with the scene it was run with."
            )
        values[f.name] = jax.numpy.asarray(value)
    return State(**values)


def _create_writer(setup, output, state, saveat, n_steps, overwrite) -> H5Writer:
    """The run file for a Setup's dynamic run: datasets for every planned frame."""
    fields = saveat.all_fields
    planned = dict.fromkeys(fields, 0)
    for s in saveat.all_steps:
        if s <= n_steps:
            for name in saveat.fields_at(s):
                planned[name] += 1
    return create_run_file(
        setup,
        output,
        state=state,
        fields=fields,
        energies=saveat.energies,
        planned={k: n for k, n in planned.items() if n},
        overwrite=overwrite,
    )


def create_run_file(
    setup, output, *, state, fields, energies, planned, overwrite, extra=None
) -> H5Writer:
    """A run file for a Setup: its scene's TOML and title (if any), its parameters, its
    conditions, datasets for `planned` frames of `fields` ({field: count}; the frames'
    shapes those of `_frame`), `extra` (see H5Writer.create), and a restart point at
    `state`."""
    sim, scene = setup.simulation, setup.scene
    frame_shapes = jax.eval_shape(lambda s: _frame(sim, s, fields, energies), state)
    return H5Writer.create(
        output,
        lattice=sim.lattice,
        frame_shapes=frame_shapes,
        planned=planned,
        state=host_state(state),
        scene_toml="" if scene is None else scene.to_toml(),
        title="" if scene is None else scene.title,
        version=__version__,
        parameters=setup.parameters(),
        overwrite=overwrite,
        conditions=condition_layout(sim),
        extra=extra,
    )
