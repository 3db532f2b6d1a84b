"""The members of a sweep: Setups that differ only in array values, stacked for `vmap`."""

import dataclasses
import math
from collections.abc import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._driver import Setup
from .._errors import SceneError
from .._state import State
from .._stepper import Simulation
from ._vary import key_units, member_values, parse_vary, set_key, set_keys


def _host(x):
    return np.asarray(jax.device_get(x))


def _same(leaves) -> bool:
    first = _host(leaves[0])
    return all(
        _host(x).shape == first.shape and np.array_equal(_host(x), first, equal_nan=True)
        for x in leaves[1:]
    )


@dataclasses.dataclass(frozen=True)
class Sweep:
    """Members of one compiled batch: Setups that share every static choice (grid,
    stencil, laws, step count, save schedule) and differ in array values.

    template: member 0's Setup (its static parts and shared arrays serve every member);
    varied: a Simulation holding, with a leading member axis, only the leaves that
    differ between members (None elsewhere); shared: the other leaves, once;
    states: the members' start States stacked on a leading axis; parameters: {key:
    [n_members]} (what was varied, in SI units `units[key]`); scenes: each member's
    Scene (None for members made in Python); dt_limits: each member's stability
    limit (s).
    """

    template: Setup
    varied: Simulation
    shared: Simulation
    states: State
    parameters: dict
    units: dict
    scenes: tuple
    dt_limits: tuple

    # `--vary KEY=VALUES` as (key, values): 'a,b,c' or 'start:stop:count'.
    parse_vary = staticmethod(parse_vary)

    @property
    def n_members(self) -> int:
        return int(jax.tree_util.tree_leaves(self.states)[0].shape[0])

    @classmethod
    def from_setups(
        cls,
        setups: Sequence[Setup],
        parameters: dict[str, Sequence] | None = None,
        *,
        units: dict[str, str] | None = None,
    ) -> "Sweep":
        """Stack Setups that differ only in array values (e.g. made by `eqx.tree_at`).

        Arguments:
            setups: the members, in order.
            parameters: {name: one value per member}, stored beside the results
                (default: the member index).
            units: {name: SI unit} of the parameters.

        Raises:
            SceneError: the Setups differ in something a batch cannot vary (grid,
                stencil, laws, step count, time step, saves), named in one line.
        """
        setups = list(setups)
        if not setups:
            raise SceneError("a sweep needs at least one member.")
        first = setups[0]
        for i, s in enumerate(setups[1:], start=1):
            why = _static_difference(first, s)
            if why:
                raise SceneError(
                    f"sweep member {i} differs from member 0 in {why}; a batch shares its "
                    "grid, stencil, laws, step count and saves (run such members as separate "
                    "sweeps or runs)."
                )
        sims = [s.simulation for s in setups]
        leaves = [jax.tree_util.tree_leaves(s) for s in sims]
        varied_mask = [not _same(column) for column in zip(*leaves, strict=True)]
        treedef = jax.tree_util.tree_structure(first.simulation)
        is_varied = jax.tree_util.tree_unflatten(treedef, varied_mask)
        varied_parts = [eqx.partition(s, is_varied)[0] for s in sims]
        shared = eqx.partition(first.simulation, is_varied)[1]
        varied = jax.tree.map(lambda *xs: jnp.stack(xs), *varied_parts)
        states = jax.tree.map(lambda *xs: jnp.stack(xs), *[s.state for s in setups])
        n = len(setups)
        if parameters is None:
            parameters = {"member": list(range(n))}
        params = {}
        for key, values in parameters.items():
            values = list(values)
            if len(values) != n:
                raise SceneError(
                    f"sweep parameter {key!r} has {len(values)} values for {n} members."
                )
            params[key] = np.asarray(values)
        return cls(
            template=first,
            varied=varied,
            shared=shared,
            states=states,
            parameters=params,
            units={k: (units or {}).get(k, "") for k in params},
            scenes=tuple(s.scene for s in setups),
            dt_limits=tuple(s.dt_limit for s in setups),
        )

    @classmethod
    def from_scene(cls, scene, vary: dict[str, Sequence], *, zipped: bool = False) -> "Sweep":
        """Members made from a Scene by setting scene keys (e.g. "load.0.force.1",
        "material.fracture_energy", "model.break_ratio") to each combination of values
        (or, zipped, to the i-th values together).

        Members share one time step: the smallest a member's scene chooses (so a sweep
        over stiffness runs every member at the stiffest member's step).

        Raises:
            SceneError: a key that the scene lacks (with the closest name), a value the
                scene refuses, or members that cannot share one batch.
        """
        from ..scene import Scene

        if scene.time.quasi_static:
            raise SceneError(
                "a sweep runs dynamic scenes, and time.scheme is 'quasi_static': run its "
                "members one by one (pdfrac run, or pdfrac_jax.quasi_static in a loop)."
            )
        base = scene.to_dict()
        rows = member_values(vary, zipped=zipped)
        scenes = []
        for row in rows:
            data = set_keys(base, row)
            try:
                scenes.append(Scene.from_dict(data))
            except SceneError as exc:
                listed = ", ".join(f"{k} = {v!r}" for k, v in row.items())
                raise SceneError(f"sweep member with {listed}: {exc}") from None
        setups = [s.build() for s in scenes]
        dts = {s.dt for s in setups}
        if len(dts) > 1 and not any(s.time.dt is not None for s in scenes):
            dt = min(dts)
            scenes = [Scene.from_dict(set_key(s.to_dict(), "time.dt", dt)) for s in scenes]
            setups = [s.build() for s in scenes]
        parameters = {k: [row[k] for row in rows] for k in vary}
        return cls.from_setups(setups, parameters, units={k: key_units(k) for k in parameters})

    def member_setup(self, i: int) -> Setup:
        """Member i as a Setup of its own (to run or inspect it alone)."""
        take = lambda x: x[i]  # noqa: E731
        t = self.template
        return Setup(
            simulation=eqx.combine(jax.tree.map(take, self.varied), self.shared),
            state=jax.tree.map(take, self.states),
            saveat=t.saveat,
            points=t.points,
            n_steps=t.n_steps,
            dt=t.dt,
            dt_limit=self.dt_limits[i],
            energy_tolerance=t.energy_tolerance,
            check_every=t.check_every,
            scene=self.scenes[i],
        )

    def batch(self, start: int, stop: int) -> tuple[Simulation, State]:
        """The varied leaves and the start states of members start..stop-1."""
        take = lambda x: x[start:stop]  # noqa: E731
        return jax.tree.map(take, self.varied), jax.tree.map(take, self.states)


def _static_difference(a: Setup, b: Setup) -> str:
    """What makes two Setups impossible to batch ('' if nothing)."""
    checks = (
        ("grid shape", a.simulation.lattice.shape, b.simulation.lattice.shape),
        ("stencil (horizon / spacing)", a.simulation.lattice.offsets, b.simulation.lattice.offsets),
        ("step count (time.end)", a.n_steps, b.n_steps),
        ("time step", a.dt, b.dt),
        ("saves (output)", a.saveat, b.saveat),
        ("components", _components(a.simulation), _components(b.simulation)),
        (
            "component settings (static fields)",
            jax.tree_util.tree_structure(a.simulation),
            jax.tree_util.tree_structure(b.simulation),
        ),
        (
            "state layout",
            jax.tree_util.tree_structure(a.state),
            jax.tree_util.tree_structure(b.state),
        ),
    )
    for what, x, y in checks:
        if x != y:
            return f"{what} ({_short(x)} vs {_short(y)})"
    shapes = [(x.shape, x.dtype) for x in jax.tree_util.tree_leaves((a.simulation, a.state))] != [
        (x.shape, x.dtype) for x in jax.tree_util.tree_leaves((b.simulation, b.state))
    ]
    return "array shapes or dtypes (precision)" if shapes else ""


def _components(sim) -> str:
    m = sim.model
    parts = [type(m.potential).__name__, type(m.influence).__name__, type(m.degradation).__name__]
    parts += [type(load.time_function).__name__ for load in sim.loads]
    return ", ".join(parts)


def _short(x) -> str:
    if isinstance(x, jax.tree_util.PyTreeDef):
        return "differ"
    text = repr(x)
    return text if len(text) < 60 else text[:57] + "..."


def batch_size_for(per_member_bytes: float, n_members: int, n_devices: int = 1) -> int:
    """Members per batch that fit the memory a run may use (a multiple of n_devices)."""
    from ..scene._size import BASE_BYTES, available_memory

    free = available_memory()
    if free is None:
        return n_members
    fit = max(1, int(0.8 * (free - BASE_BYTES) // max(per_member_bytes, 1.0)))
    size = min(n_members, fit)
    if n_devices > 1:
        size = max(n_devices, size - size % n_devices)
    return max(1, size)


def n_batches(n_members: int, size: int) -> int:
    return math.ceil(n_members / size)


def _member_bytes(setup) -> float:
    """Estimated peak bytes one more member adds to a batch (the scene estimate, less
    the fixed cost of Python, JAX and compilation)."""
    from ..scene._size import BASE_BYTES, estimate

    lattice = setup.simulation.lattice
    if setup.scene is not None:
        est = estimate(setup.scene, lattice.spacing.dtype.itemsize)
        return est["peak_bytes"] - BASE_BYTES - est["compile_bytes"]
    leaves = jax.tree_util.tree_leaves((setup.simulation, setup.state))
    return 4.0 * sum(x.nbytes for x in leaves)


def _check_csv(path: str, overwrite: bool) -> None:
    import os

    from .._errors import RunFileError

    if not str(path).endswith(".csv"):
        raise RunFileError(f"summary {path!r} does not end in .csv.")
    if os.path.exists(path) and not overwrite:
        raise RunFileError(
            f"summary {path!r} exists; pass --overwrite (overwrite=True) or another name."
        )
