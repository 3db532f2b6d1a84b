"""The compiled programs of a sweep: each maps the single-run program over the members
of a batch with `vmap` (only the varied leaves and the states carry a member axis), and
the batch's placement on a "members" device mesh."""

import equinox as eqx
import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .._driver._checks import balance
from .._driver._frames import _frame
from .._energies import energies
from .._jit import dispatch_jit
from .._sharding import make_mesh
from .._stepper import _is_finite, _scan_steps, step


def _member(varied, shared):
    return eqx.combine(varied, shared)


@dispatch_jit
def batch_advance(varied, shared, states, n_steps: int):
    """n_steps steps of every member (leading axis of varied and states), one program."""
    return jax.vmap(lambda v, s: _scan_steps(_member(v, shared), s, n_steps))(varied, states)


@dispatch_jit(light=True)
def batch_frame(varied, shared, states, fields: tuple[str, ...], with_energies: bool):
    return jax.vmap(lambda v, s: _frame(_member(v, shared), s, fields, with_energies))(
        varied, states
    )


@dispatch_jit(light=True)
def batch_balance(varied, shared, states):
    return jax.vmap(lambda v, s: balance(energies(_member(v, shared), s)))(varied, states)


@dispatch_jit(light=True)
def batch_first_nonfinite(varied, shared, states, n_steps: int):
    """Per member: the first step (as state.step counts) whose u or v is not finite, or -1."""

    def one(v, s):
        sim = _member(v, shared)

        def body(carry, _):
            st, first = carry
            st = step(sim, st)
            first = jax.numpy.where((first < 0) & ~_is_finite(st), st.step, first)
            return (st, first), None

        init = (s, jax.numpy.asarray(-1, jax.numpy.int32))
        (_, first), _ = jax.lax.scan(body, init, None, length=n_steps)
        return first

    return jax.vmap(one)(varied, states)


def member_mesh(devices) -> Mesh | None:
    """A one-axis mesh "members" over `devices` (a count or a list), None for one device."""
    return make_mesh(devices, "members")


def _repeat_last(x, pad: int):
    x = np.asarray(x)
    return np.concatenate([x] + [x[-1:]] * pad)


def _place(mesh, varied, shared, states):
    """Member axes split over the mesh, shared leaves replicated; a batch that does not
    split evenly is padded with copies of its last member (the caller drops them)."""
    if mesh is None:
        return varied, shared, states
    pad = -jax.tree_util.tree_leaves(states)[0].shape[0] % mesh.devices.size
    if pad:
        varied, states = (jax.tree.map(lambda x: _repeat_last(x, pad), t) for t in (varied, states))
    split = NamedSharding(mesh, PartitionSpec("members"))
    whole = NamedSharding(mesh, PartitionSpec())
    put = lambda tree, s: jax.tree.map(lambda x: jax.device_put(x, s), tree)  # noqa: E731
    return put(varied, split), put(shared, whole), put(states, split)
