"""Scene-level entry points: run a scene to an HDF5 file, and describe its cost."""

import importlib.resources
import time as _time

import jax
import numpy as np

from ._errors import SceneError
from ._model import kernel
from ._output import H5Writer
from ._run import Solution, solve
from ._scene import Scene
from ._solver import advance, initial_state
from ._state import State

BUILTIN_SCENES = ("paper_branching", "paper_straight", "small")
DEFAULT_SCENE = "paper_branching"


def load_scene(name_or_path: str | None = None) -> Scene:
    """A built-in scene by name (default: the paper's branching plate) or a TOML file."""
    name = name_or_path or DEFAULT_SCENE
    if name in BUILTIN_SCENES:
        text = importlib.resources.files("pdfrac_jax").joinpath(f"scenes/{name}.toml").read_text()
        return Scene.from_toml(text)
    if not name.endswith(".toml"):
        raise SceneError(
            f"scene {name!r} is neither a built-in scene {BUILTIN_SCENES} nor a .toml file."
        )
    return Scene.from_toml(name)


def _parameters(sim, info) -> dict:
    pot = sim.model.potential
    return {
        "dt": (info["dt"], "s"),
        "dt_limit": (info["dt_limit"], "s"),
        "C_plus": (float(pot.C_plus), "J/m^2"),
        "bond_stiffness": (float(pot.curvature_at_zero()), "J/m^3"),
        "critical_r": (float(pot.critical_r), "m^(1/2)"),
        "density": (float(sim.model.density), "kg/m^3"),
        "spacing": (float(sim.lattice.spacing), "m"),
        "horizon": (float(sim.lattice.horizon), "m"),
    }


def run_scene(
    scene: Scene, output: str | None = None, *, progress: bool = False, version: str = ""
) -> Solution:
    """Run a scene; with `output`, frames stream to HDF5 (+ XDMF) as they are computed."""
    sim, info = scene.build()
    u0, v0 = scene.initial_fields(info["points"])
    state = initial_state(sim, u0, v0)
    saveat = scene.saveat(info["dt"], info["n_steps"])
    writer = None
    if output is not None:
        writer = H5Writer(
            output,
            scene_toml=scene.to_toml(),
            title=scene.title,
            version=version,
            lattice=sim.lattice,
            parameters=_parameters(sim, info),
        )
    try:
        solution = solve(
            sim,
            state,
            info["n_steps"],
            saveat,
            on_frame=None if writer is None else writer.write_frame,
            energy_tolerance=scene.time.energy_tolerance,
            check_every=scene.time.check_every,
            progress=progress,
            keep_frames=writer is None,
        )
        if writer is not None:
            writer.close(
                attrs=dict(
                    wall_time_s=solution.wall_time,
                    compile_time_s=solution.compile_time,
                    n_steps=info["n_steps"],
                )
            )
    finally:
        if writer is not None:
            writer.close()  # no-op once closed; closes the file if solve raised
    return solution


def describe(scene: Scene, *, timing_steps: int = 20) -> dict:
    """Size, memory, time step and (if timing_steps > 0) a measured run-time estimate."""
    sim, info = scene.build()
    lattice = sim.lattice
    n_nodes = int(np.sum(np.asarray(lattice.material)))
    n_bonds = int(np.sum(np.asarray(lattice.intact0)))
    u0, v0 = scene.initial_fields(info["points"])
    state: State = initial_state(sim, u0, v0)
    state_bytes = sum(x.nbytes for x in jax.tree_util.tree_leaves(state))
    static_bytes = sum(x.nbytes for x in jax.tree_util.tree_leaves(sim))
    out = dict(
        title=scene.title,
        grid=lattice.shape,
        nodes=n_nodes,
        bonds=n_bonds,
        offsets=len(lattice.offsets),
        horizon_ratio=float(lattice.horizon / lattice.spacing),
        kernel_max=float(kernel(sim.model, lattice).max()),
        state_bytes=state_bytes,
        static_bytes=static_bytes,
        bytes_per_node=(state_bytes + static_bytes) / lattice.n_nodes,
        dt=info["dt"],
        dt_limit=info["dt_limit"],
        n_steps=info["n_steps"],
    )
    if timing_steps > 0:
        t0 = _time.perf_counter()
        state = jax.block_until_ready(advance(sim, state, timing_steps))
        out["compile_s"] = _time.perf_counter() - t0
        t0 = _time.perf_counter()
        jax.block_until_ready(advance(sim, state, timing_steps))
        per_step = (_time.perf_counter() - t0) / timing_steps
        out["ms_per_step"] = 1e3 * per_step
        out["estimated_run_s"] = per_step * info["n_steps"] + out["compile_s"]
    return out
