"""Scene-level jobs behind the CLI: run a scene to a file, and describe what a run costs."""

import time as _time

import jax
import numpy as np

from ._cost import run_pieces
from ._driver import Setup, Solution, solve
from ._model import kernel
from ._static import QuasiStatic, quasi_static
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
) -> Solution | QuasiStatic:
    """Build and run a scene; with `output`, frames stream to HDF5 (+ XDMF) as they come.

    Arguments:
        scene: a Scene (built here) or an already built Setup.
        output: the HDF5 run file, or None to keep the frames in memory only.
        progress: print a progress line to stderr.
        overwrite, resume, restart_every, devices: see `solve`.

    Returns:
        The Solution (frames kept in memory only when there is no output file); for a
        quasi-static scene the QuasiStatic record of `quasi_static` (restart_every and
        devices do not apply: a restart point follows every load time).
    """
    setup = scene.build() if isinstance(scene, Scene) else scene
    if setup.load_times is not None:  # time.scheme = "quasi_static"
        return quasi_static(
            setup, output=output, overwrite=overwrite, resume=resume, progress=progress
        )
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
        dt, dt_limit (s), n_steps; conditions: one line per prescribed motion, traction
        and no-fail region; for a Scene the estimates made before building
        (estimated_peak_bytes of `pdfrac run`, estimated_compile_s of its step). With
        timing: compile_s, ms_per_step, estimated_run_s, and pieces: what the step
        program contains and what each piece of the run costs (`_cost.run_pieces`).
        A quasi-static Setup has load_times (s) instead, and with timing compile_s,
        s_per_load_step, newton_steps and estimated_run_s.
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
        conditions=condition_lines(setup),
    )
    if estimate is not None:
        out["estimated_peak_bytes"] = estimate["peak_bytes"]
        out["estimated_compile_s"] = estimate["compile_s"]
    if setup.load_times is not None:
        out["load_times"] = setup.load_times
        if timing_steps > 0:
            out.update(_time_load_step(setup))
        return out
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


def _time_load_step(setup: Setup) -> dict:
    """A quasi-static Setup's cost: compiling and solving its first load time's
    equilibrium, then the second's from it (s). Breaking rounds add solves."""
    from ._static import equilibrium

    sim, times = setup.simulation, setup.load_times
    solve = jax.jit(equilibrium)
    t0 = _time.perf_counter()
    eq = jax.block_until_ready(solve(sim, setup.state, times[min(1, len(times) - 1)]))
    compile_s = _time.perf_counter() - t0
    t0 = _time.perf_counter()
    eq = jax.block_until_ready(solve(sim, eq.state, times[min(2, len(times) - 1)]))
    per_step = _time.perf_counter() - t0
    return dict(
        compile_s=compile_s,
        s_per_load_step=per_step,
        newton_steps=int(eq.newton_steps),
        estimated_run_s=compile_s + per_step * len(times),
    )


def condition_lines(setup: Setup) -> list[str]:
    """What the scene holds, pushes and protects, one line each (for `pdfrac info`)."""
    from ._conditions import AXES

    sim, scene = setup.simulation, setup.scene
    lines = []
    for m in sim.motions:
        axes = "".join(AXES[c] for c in m.components)
        values = np.asarray(m.values)[:, np.asarray(m.mask)]
        unit = "m" if m.kind == "displacement" else "m/s"
        span = ", ".join(f"{v.min():.4g}..{v.max():.4g}" for v in values)
        release = float(m.release)
        lines.append(
            f"motion {m.name!r}: {m.kind} of {axes} on {int(np.sum(np.asarray(m.mask)))} "
            f"nodes, value {span} {unit} x {type(m.time_function).__name__}"
            + (f", released at {release:.4g} s" if np.isfinite(release) else "")
        )
    for i, spec in enumerate(scene.traction if scene is not None else ()):
        lines.append(f"traction[{i}]: {list(spec.traction)} N/m^2 on the boundary in its region")
    if sim.no_fail is not None:
        lines.append(
            f"no-fail: {int(np.sum(np.asarray(sim.no_fail.mask)))} nodes (bonds never degrade)"
        )
    contact = sim.model.contact
    if contact is not None:
        lines.append(
            f"contact: penalty on unbonded pairs closer than {float(contact.radius):.4g} m "
            f"({float(contact.radius / sim.lattice.spacing):.3g} h), stiffness "
            f"{float(contact.stiffness):.3g} g''(0)"
        )
    for d in sim.impactors:
        mass = "keeps its velocity" if d.mass is None else f"mass {float(d.mass):.4g} kg/m"
        lines.append(
            f"impactor {d.name!r}: disc of radius {float(d.radius):.4g} m at "
            f"{_rounded(d.start)} m, velocity {_rounded(d.start_velocity)} "
            f"m/s, {mass}, penalty {float(d.stiffness):.4g} N/m^4"
        )
    if scene is not None and scene.initial.parts:
        lines.append(f"initial parts: {len(scene.initial.parts)} region(s) with own velocity")
    return lines


def _rounded(vector) -> list[float]:
    return [float(f"{x:.4g}") for x in np.asarray(vector).tolist()]
