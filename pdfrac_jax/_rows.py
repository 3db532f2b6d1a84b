"""Large stencils as a scan over rows of half offsets, so that compiling does not grow with m.

Unrolled per half offset (`_model`, `_stepper`), the step's program grows with the stencil:
compiling took 1.2 / 5.3 / 24.5 s at m = 3 / 6 / 10 on the small plate, and XLA's fused
kernels slowed from 2.2 to 14 and 34 ns a bond (m = 3 / 6 / 10, paper grid, float32).
Here the half offsets o = (key, s) are laid out in rows of equal key, the offset's first
component a (or, in 3D past `KEY_MAX_SLOTS`, its first two (a, b)), each row holding the
same slots s (the remaining components that occur anywhere in the stencil; a slot absent
from a row is a dummy bond that carries nothing). A `lax.scan` runs over the rows (a from
R down) and unrolls only the slots:

- a node field's far ends f(x + (key, s)) are a static slice per slot of the row's window
  of the padded field (a dynamic slice at the key, made by the row before and carried);
- a bond's share at its far end, b(x - (key, s)), is summed over the row's slots by static
  shifts of the slot axes and added to the node fields through a window at -key.

Bonds live on the *row domain*: x >= -p (p = halo) on every axis, below the grid's end
along x (a >= 0: a bond there reaches no node of the grid) and up to p beyond it on the
trailing axes, the last axis rounded up to whole vectors (`LAST_AXIS_MULTIPLE`). The
per-bond state is laid out in the rows (a gather) on the way in and back in offset order
on the way out, so the State keeps its [n_offsets, *grid] layout. The sums run in the
same order whatever the domain, so 2D and 3D keyed by a give the same bits as the
earlier scheme (a carried copy shifted one node per row); keyed by (a, b), the far
shares are summed per (a, b) row, not per a, and move by rounding.

`uses_rows` says which stencils take this path: from `ROW_MIN_OFFSETS` half offsets
on. Below it the unrolled step is faster (2D m = 3: 2.2 ns a bond unrolled, 6-10 here);
the seed's m = 3 is never touched. The step's bond pass has its own threshold,
`step_on_rows`: unrolled on stacks of offsets (`_bond_groups.grouped_bond_update`) it is
faster than here up to 2D m = 5 and 3D m = 4.
"""

import functools
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from jax import lax

#: From this many half offsets on, the rows (2D m >= 5, 3D m >= 3; 2D m = 4 has 22).
ROW_MIN_OFFSETS = 25

#: A row is keyed by the offset's first component while the others take this many slots
#: or fewer (2D always; 3D m = 3 and 4: 23 and 45 slots); beyond it, in 3D, by its
#: first two, the slots then being the last component's values (3D m = 5: 9 slots
#: unrolled where they would be 69; compiling the step 3.0 s against 13.9 s, a step
#: 0.5x as long). At 3D m = 4 the (a, b) key compiled faster but stepped 1.3-1.5x
#: slower (a thin block on rows) and ran its frames 2.6-5x as long.
KEY_MAX_SLOTS = 50

#: The row domain's last axis is a multiple of this (8 floats, an AVX vector): 14 long
#: on a 10-node-thick block, the bonds' kernels took 2.7-3x as long per bond as at 16.
LAST_AXIS_MULTIPLE = 8

#: From this many half offsets on, per dimension, the step's bond pass too: 2D m >= 6,
#: 3D m >= 4.2 (152; 3D m = 4 has 125). Below it the step runs unrolled on stacks of
#: offsets (`_bond_groups.grouped_bond_update`). Against the rows a step took 0.45-0.52x
#: the time at 3D m = 3 (48^3 and 100^3 nodes) and 0.66-0.78x at m = 4 (a 40^3 run),
#: compiling in 6.0-7.1 s against 8.2-8.9 s. At 3D m = 5 (242) the stacks were no
#: faster than rows keyed by a (1.05-1.17x on 40^3), with 1.8x the temporaries; keyed
#: by (a, b), the rows step in half that time (docs: Performance).
#: In 2D they gain less beyond m = 5 (paper grid: 0.89x at m = 6, 0.96x at m = 10) and
#: compile longer (5.6 against 3.6 s at m = 10) with 3.3x the temporaries. The other
#: passes (energies, frames) stay on rows from `ROW_MIN_OFFSETS`: unrolled they compiled
#: 4x as long.
STEP_ROW_MIN_OFFSETS = {2: 50, 3: 150}

#: The step's bond pass also stays on rows where the grid's last axis, halo included,
#: is this short or shorter: there the unrolled step compiled 2-3x as long as on rows
#: (7.8-10.7 s against 3.5-4.1 s on 100 x 50 x 10-12 nodes) for little or no gain a step.
STEP_ROW_MAX_LAST_AXIS = 16

REDUCTIONS = ("add", "max", "div")


def uses_rows(lattice) -> bool:
    """Whether the lattice's bond passes run as the scan over rows."""
    return len(lattice.offsets) >= ROW_MIN_OFFSETS


def step_on_rows(lattice) -> bool:
    """Whether the step's bond pass (and the force that must match it bit for bit: the
    reversible adjoint's) runs as the scan over rows."""
    if len(lattice.offsets) >= STEP_ROW_MIN_OFFSETS[lattice.dim]:
        return True
    short = lattice.shape[-1] + 2 * lattice.halo <= STEP_ROW_MAX_LAST_AXIS
    return uses_rows(lattice) and short


class RowPlan(NamedTuple):
    """The stencil laid out in rows: a row holds the offsets o that share their first
    components, `keys[i]` (a row's key: (a,), or (a, b) in 3D past `KEY_MAX_SLOTS`; in
    the scan's order, a from the largest down, b up), and the slots are the remaining
    components that occur anywhere (`slots`, ascending). `index[i, j]` is the offset
    keys[i] + slots[j] or n_offsets where the stencil lacks it; `flat[k]` is offset k's
    place in the rows read in order."""

    keys: tuple[tuple[int, ...], ...]
    slots: tuple[tuple[int, ...], ...]
    index: np.ndarray
    flat: np.ndarray


@functools.lru_cache(maxsize=16)
def row_plan(offsets: tuple[tuple[int, ...], ...]) -> RowPlan:
    key_length = 1
    if len({o[1:] for o in offsets}) > KEY_MAX_SLOTS:
        key_length = len(offsets[0]) - 1
    keys = tuple(sorted({o[:key_length] for o in offsets}, key=lambda k: (-k[0],) + k[1:]))
    slots = tuple(sorted({o[key_length:] for o in offsets}))
    row_of = {k: i for i, k in enumerate(keys)}
    slot_of = {s: j for j, s in enumerate(slots)}
    n = len(offsets)
    index = np.full((len(keys), len(slots)), n, dtype=np.int32)
    for k, o in enumerate(offsets):
        index[row_of[o[:key_length]], slot_of[o[key_length:]]] = k
    in_order = index.reshape(-1)
    flat = np.empty(n, dtype=np.int32)
    flat[in_order[in_order < n]] = np.nonzero(in_order < n)[0]
    return RowPlan(keys, slots, index, flat)


def _crop(x, lead: int, starts, shape):
    return x[
        (slice(None),) * lead + tuple(slice(a, a + n) for a, n in zip(starts, shape, strict=True))
    ]


def _window(x, lead: int, starts, sizes):
    """x[..., starts : starts + sizes] on the first len(sizes) trailing axes, the others
    whole; `starts` may be traced."""
    zero = jnp.zeros((), jnp.int32)
    k = len(sizes)
    starts = (zero,) * lead + tuple(starts[i] for i in range(k)) + (zero,) * (x.ndim - lead - k)
    return lax.dynamic_slice(x, starts, x.shape[:lead] + tuple(sizes) + x.shape[lead + k :])


def over_bonds(lattice, body, *, nodes=(), bonds=(), constants=(), reduce=()):
    """Run `body` on every half bond, row by row (the module's scan).

    Arguments:
        lattice: the Lattice (its `pad` exchanges halos inside `shard_map`).
        body: `body(ends, bonds, constants) -> (new_bonds, terms)`. `ends` holds, per
            node field, its (near, far) values on the row domain; `bonds` the per-bond
            arrays' values (None stays None); `constants` the offset's entries (zero for
            a dummy slot, whose bonds are False and zero: a body must give it nothing).
            `new_bonds`: per-bond arrays on the row domain (or None); `terms`: one value
            per entry of `reduce`, given to both ends, or `(value, None)` for the near
            end only.
        nodes: node fields [..., *grid].
        bonds: per-bond arrays [n_offsets, *grid] (or None).
        constants: per-offset arrays [n_offsets, ...].
        reduce: per term, how it reaches the nodes: "add" (b(x) + b(x - o)), "max",
            or "div", the vector sum of e (b(x) - b(x - o)) (a force from its bonds'
            magnitudes b; e the offset's unit vector).

    Returns:
        (new bond arrays [n_offsets, *grid] in offset order, node fields: [*grid], or
        [d, *grid] for a "div" term).
    """
    for how in reduce:
        if how not in REDUCTIONS:
            raise ValueError(f"reduce = {how!r}; use one of {REDUCTIONS}.")
    plan = row_plan(lattice.offsets)
    p, shape, d = lattice.halo, lattice.shape, lattice.dim
    # The row domain, where the bonds' near ends x lie: x >= -p on every axis, below the
    # grid's end along x (a >= 0: a bond there reaches no node of the grid) and up to p
    # beyond it on the trailing axes.
    dom = (shape[0] + p,) + tuple(n + 2 * p for n in shape[1:])
    # The last axis rounded up to whole vectors (its extra bonds reach no node).
    extra = -dom[-1] % LAST_AXIS_MULTIPLE
    dom = dom[:-1] + (dom[-1] + extra,)

    def grow_last(x, fill=0):
        return jnp.pad(x, [(0, 0)] * (x.ndim - 1) + [(0, extra)], constant_values=fill)

    k = len(plan.keys[0])  # the key's axes: dynamic windows; the slots': static slices
    keys = jnp.asarray(np.array(plan.keys, np.int32).reshape(len(plan.keys), k))

    near, padded_fields = [], []
    for f in nodes:
        lead = f.ndim - d
        padded = grow_last(lattice.pad(f, 2 * p))  # position x at index x + 2p
        near.append(_crop(padded, lead, (p,) * d, dom))
        padded_fields.append(padded)

    in_order = jnp.asarray(plan.index.reshape(-1))
    rows_shape = plan.index.shape

    def to_rows(x, fill):
        return jnp.take(x, in_order, axis=0, mode="fill", fill_value=fill).reshape(
            rows_shape + x.shape[1:]
        )

    bond_rows = []
    for b in bonds:
        if b is None:
            bond_rows.append(None)
            continue
        fill = False if b.dtype == jnp.bool_ else 0
        padded = grow_last(lattice.pad(b, p, fill=fill), fill)
        bond_rows.append(to_rows(_crop(padded, 1, (0,) * d, dom), fill))
    const_rows = [to_rows(jnp.asarray(c), 0) for c in constants]

    def fill_of(how):
        return -jnp.inf if how == "max" else 0.0

    def combine(how):
        return jnp.maximum if how == "max" else jnp.add

    grid_start = (p,) * d
    # Accumulators: one per term, d per "div" term (its vector's components).
    acc_how = [how for how in reduce for _ in range(d if how == "div" else 1)]
    acc_index = np.cumsum([0] + [d if how == "div" else 1 for how in reduce])[:-1]
    # A row's far shares, T(z, y) = sum_s b(z, y - s) on the row domain's key axes and
    # the grid's slot axes: node y's share of the bond at y - (key, s) is T(y_key - key).
    share_dom = dom[:k] + shape[k:]
    # The far ends f(x + (key, c)) are a static slice per slot of the row's windows of
    # the padded fields, each made by the row before it and carried: read through the
    # traced index, not copied out, they made the bonds' kernels 4-5x slower.

    def far_windows(key):
        return [_window(f, f.ndim - d, p + key, dom[:k]) for f in padded_fields]

    def row(carry, xs):
        far_rows, near_acc, far_acc = carry
        key, next_key, rows_b, rows_c, unit = xs
        new_per_slot, terms_per_slot = [], []
        for j, s in enumerate(plan.slots):
            ends = []
            for f_near, f_far in zip(near, far_rows, strict=True):
                lead = f_near.ndim - d
                start = (0,) * k + tuple(p + c for c in s)
                ends.append((f_near, _crop(f_far, lead, start, dom)))
            b_j = tuple(None if b is None else b[j] for b in rows_b)
            c_j = tuple(c[j] for c in rows_c)
            new, terms = body(tuple(ends), b_j, c_j)
            new_per_slot.append(new)
            terms_per_slot.append(terms)
        # Each bond's values made once (stacked behind a barrier): fused into every read
        # of them, XLA redid a bond's work per read (3-10x slower).
        near_only = [isinstance(terms_per_slot[0][t], tuple) for t in range(len(reduce))]
        stacked = lax.optimization_barrier(
            [
                jnp.stack(
                    [
                        terms_per_slot[j][t][0] if near_only[t] else terms_per_slot[j][t]
                        for j in range(len(plan.slots))
                    ]
                )
                for t in range(len(reduce))
            ]
        )
        near_acc, far_acc = list(near_acc), list(far_acc)
        for t, how in enumerate(reduce):
            op = combine(how)
            parts = range(d) if how == "div" else (None,)
            for c in parts:
                i = acc_index[t] + (0 if c is None else c)
                shares = None
                for j, s in enumerate(plan.slots):
                    value = stacked[t][j] if c is None else unit[j, c] * stacked[t][j]
                    near_acc[i] = op(near_acc[i], _crop(value, 0, grid_start, shape))
                    if not near_only[t]:
                        start = (0,) * k + tuple(p - c_ for c_ in s)
                        shifted = _crop(value, 0, start, share_dom)
                        shares = shifted if shares is None else op(shares, shifted)
                if shares is not None:
                    far_acc[i] = op(far_acc[i], _window(shares, 0, p - key, shape[:k]))
        n_new = len(new_per_slot[0])
        ys = tuple(
            None
            if new_per_slot[0][i] is None
            else jnp.stack([new_per_slot[j][i] for j in range(len(plan.slots))])
            for i in range(n_new)
        )
        return (far_windows(next_key), near_acc, far_acc), ys

    dtype = lattice.spacing.dtype
    near_init = [jnp.full(shape, fill_of(how), dtype) for how in acc_how]
    far_init = [jnp.full(shape, fill_of(how), dtype) for how in acc_how]
    unit_rows = to_rows(jnp.asarray(lattice.unit_vectors, dtype), 0)
    (_, near_acc, far_acc), ys = lax.scan(
        row,
        (far_windows(keys[0]), near_init, far_init),
        (keys, jnp.roll(keys, -1, axis=0), bond_rows, const_rows, unit_rows),
    )
    flat = jnp.asarray(plan.flat)
    new_bonds = tuple(
        None
        if y is None
        else _crop(jnp.take(y.reshape((-1,) + y.shape[2:]), flat, axis=0), 1, grid_start, shape)
        for y in ys
    )
    fields = []
    for how, own, other in zip(acc_how, near_acc, far_acc, strict=True):
        fields.append(own - other if how == "div" else combine(how)(own, other))
    out = []
    for t, how in enumerate(reduce):
        i = acc_index[t]
        out.append(jnp.stack(fields[i : i + d]) if how == "div" else fields[i])
    return new_bonds, tuple(out)
