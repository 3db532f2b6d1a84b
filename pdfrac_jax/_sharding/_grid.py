"""One grid split along x over several devices: `shard_map` over slabs of nodes, the
stencil's reach exchanged with the neighbouring slabs by `lax.ppermute` each step.

Every node field and bond array ([..., nx, ny]) is split along nx into equal slabs;
scalars (parameters, time, energy sums) are replicated. Inside the step a slab's
lattice pads its x halo with the neighbours' edge values (`Lattice.pad`), so each node
computes exactly what it computes on one device: u, v and the bond state are
bit-identical; only the energy sums (reductions over all nodes, done outside the
shard_map) may differ in the last bits from the order of summation.
Per step and slab boundary, each way: u (2 x halo columns, d components) and the bond
state and history (halo columns, one per half offset).
"""

import functools

import equinox as eqx
import jax
from jax import lax
from jax.sharding import NamedSharding, PartitionSpec

from .._errors import SceneError
from .._jit import dispatch_jit
from .._lattice import Lattice
from .._state import State
from .._stepper import Simulation, fold, step
from ._mesh import make_mesh

AXIS = "x"


def grid_mesh(devices):
    """A mesh with one axis "x" over `devices` (a count or a list), None for one device."""
    return make_mesh(devices, AXIS)


def check_grid_split(lattice: Lattice, n: int) -> None:
    """The grid's x extent splits into n equal slabs at least twice the halo wide."""
    nx = lattice.shape[0]
    if nx % n:
        raise SceneError(
            f"the grid's {nx} nodes along x do not split into {n} equal slabs; choose a "
            f"device count dividing {nx} (or a body width giving a multiple of {n} nodes)."
        )
    if nx // n < 2 * lattice.halo:
        raise SceneError(
            f"{n} slabs of {nx // n} nodes are thinner than twice the stencil's reach "
            f"({2 * lattice.halo} nodes); use at most {nx // (2 * lattice.halo)} devices."
        )


def _spec(x, shape: tuple[int, ...]) -> PartitionSpec:
    dim = len(shape)
    lead = x.ndim - dim
    if lead >= 0 and tuple(x.shape[lead:]) == tuple(shape):
        return PartitionSpec(*([None] * lead), AXIS, *([None] * (dim - 1)))
    return PartitionSpec()


def grid_specs(tree, shape):
    """PartitionSpecs for every array of a pytree: grid arrays split along x."""
    return jax.tree.map(lambda x: _spec(x, shape), tree)


def place_on_grid(tree, mesh, shape):
    """The pytree's arrays put on the mesh: grid arrays split along x, others replicated."""
    return jax.tree.map(lambda x: jax.device_put(x, NamedSharding(mesh, _spec(x, shape))), tree)


def _slab(lattice: Lattice, n: int) -> Lattice:
    """The lattice of one slab (inside shard_map its arrays are already the slab's)."""
    return Lattice(
        shape=(lattice.shape[0] // n,) + lattice.shape[1:],
        offsets=lattice.offsets,
        halo=lattice.halo,
        origin=lattice.origin,
        spacing=lattice.spacing,
        horizon=lattice.horizon,
        material=lattice.material,
        intact0=lattice.intact0,
        shard_axis=AXIS,
        shard_count=n,
    )


def _scan_slab(sim: Simulation, state: State, n_steps: int, n: int) -> State:
    sim = eqx.tree_at(lambda s: s.lattice, sim, _slab(sim.lattice, n))
    # Whole-grid conditions arrive as the slab's part: their box is the slab.
    sim = _map_conditions(sim, lambda m: m.reboxed(m.mask, m.values), lambda r: r.reboxed(r.mask))

    def body(s, _):
        return step(sim, s), None

    out, _ = lax.scan(body, state, None, length=n_steps)
    return out


def _map_conditions(sim: Simulation, motion_fn, no_fail_fn) -> Simulation:
    """The Simulation with each prescribed motion and its no-fail region mapped."""
    return eqx.tree_at(
        lambda s: (s.motions, s.no_fail),
        sim,
        (
            tuple(motion_fn(m) for m in sim.motions),
            None if sim.no_fail is None else no_fail_fn(sim.no_fail),
        ),
        is_leaf=lambda x: x is None,
    )


@dispatch_jit
def advance_sharded(sim: Simulation, state: State, n_steps: int, mesh) -> State:
    """`advance` with the grid split along x over `mesh` (see `grid_mesh`): n_steps
    velocity-Verlet steps in one shard_map'ped scan, then `fold` (the sums) over the
    whole grid."""
    if sim.impactors:  # their forces are sums over the whole grid, not per slab
        raise SceneError("a grid split over devices: rigid impactors are not supported yet.")
    shape = sim.lattice.shape
    n = mesh.devices.size
    # Conditions kept on their boxes become whole-grid arrays, so that each slab holds
    # its own part of them (the arithmetic per node is the same).
    sim = _map_conditions(sim, lambda m: m.on_grid(shape), lambda r: r.on_grid(shape))
    sim_specs, state_specs = grid_specs(sim, shape), grid_specs(state, shape)
    out = jax.shard_map(
        functools.partial(_scan_slab, n_steps=n_steps, n=n),
        mesh=mesh,
        in_specs=(sim_specs, state_specs),
        out_specs=state_specs,
        check_vma=False,
    )(sim, state)
    return fold(out)
