"""Large stencils as a scan over rows of half offsets, so that compiling does not grow with m.

Unrolled per half offset (`_model`, `_stepper`), the step's program grows with the stencil:
compiling took 1.2 / 5.3 / 24.5 s at m = 3 / 6 / 10 on the small plate, and XLA's fused
kernels slowed from 2.2 to 14 and 34 ns a bond (m = 3 / 6 / 10, paper grid, float32).
Here the half offsets o = (a, s) are laid out in rows of equal first component a, each row
holding the same slots s (the trailing components that occur anywhere in the stencil; a
slot absent from a row is a dummy bond that carries nothing). A `lax.scan` runs over the
rows a = R, ..., 0 and unrolls only the slots. Every read in it is a static slice:

- a node field's far ends f(x + (a, s)) come from a carried copy of f shifted by one node
  along x per row (the copy spans R more nodes along x, so the shift loses nothing);
- a bond's share at its far end, b(x - (a, s)), is summed over the row's slots by static
  shifts of the trailing axes and carried down the rows with the same one-node shift
  (Horner's scheme: after the last row the carry holds sum_a shift^a T_a).

Bonds live on the *row domain*: the grid grown by p = halo along x, by 2p along the last
axis (the far shares' carry spans the extended domain there, and a slot's shift reads up
to p beyond it) and by p along the middle axis of 3D (the carry spans only the grid
there). On the middle axis the 2p of before computed 1.1x the bonds, and the 100 x 50 x
10 block's step ran 1.3x as long (results the same bit for bit; 2D has no middle axis
and compiles the same program). Spanning only the grid on the last axis too was tried:
1.14x slower on that block (its last axis then 16 long, against 22). The per-bond state
is laid out in the rows (a gather) on the way in and back in offset order on the way out,
so the State keeps its [n_offsets, *grid] layout.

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

#: From this many half offsets on, per dimension, the step's bond pass too: 2D m >= 6,
#: 3D m >= 4.2 (152; 3D m = 4 has 125). Below it the step runs unrolled on stacks of
#: offsets (`_bond_groups.grouped_bond_update`). Against the rows a step took 0.45-0.52x
#: the time at 3D m = 3 (48^3 and 100^3 nodes) and 0.66-0.78x at m = 4 (a 40^3 run),
#: compiling in 6.0-7.1 s against 8.2-8.9 s. At 3D m = 5 (242) the stacks were no
#: faster (1.05-1.17x on 40^3) and compiled about as long, with 1.8x the temporaries.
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
    """The stencil laid out in rows: row a (0..reach) holds the slots; `index[a, j]` is
    the offset (a, slots[j]) or n_offsets where the stencil lacks it; `flat[k]` is offset
    k's place in the rows read top down (row reach first, as the scan runs)."""

    reach: int
    slots: tuple[tuple[int, ...], ...]
    index: np.ndarray
    flat: np.ndarray


@functools.lru_cache(maxsize=16)
def row_plan(offsets: tuple[tuple[int, ...], ...]) -> RowPlan:
    reach = max(o[0] for o in offsets)
    slots = tuple(sorted({o[1:] for o in offsets}))
    slot_of = {s: j for j, s in enumerate(slots)}
    n = len(offsets)
    index = np.full((reach + 1, len(slots)), n, dtype=np.int32)
    for k, o in enumerate(offsets):
        index[o[0], slot_of[o[1:]]] = k
    top_down = index[::-1].reshape(-1)
    flat = np.empty(n, dtype=np.int32)
    flat[top_down[top_down < n]] = np.nonzero(top_down < n)[0]
    return RowPlan(reach, slots, index, flat)


def _shift_down(x, axis: int, fill):
    """x(i) <- x(i - 1) along `axis`, `fill` at i = 0."""
    widths = [(0, 0)] * x.ndim
    widths[axis] = (1, 0)
    return jnp.pad(
        lax.slice_in_dim(x, 0, x.shape[axis] - 1, axis=axis), widths, constant_values=fill
    )


def _crop(x, lead: int, starts, shape):
    return x[
        (slice(None),) * lead + tuple(slice(a, a + n) for a, n in zip(starts, shape, strict=True))
    ]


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
    p, R, shape, d = lattice.halo, plan.reach, lattice.shape, lattice.dim
    # The row domain reaches q[i] beyond the grid on trailing axis i: p on the middle
    # axis of 3D, 2p on the last, where the far shares' carry spans the extended domain.
    q = tuple(2 * p if axis == d - 1 else p for axis in range(1, d))
    dom = (shape[0] + 2 * p,) + tuple(n + 2 * q_ for n, q_ in zip(shape[1:], q, strict=True))
    far_dom = (dom[0],) + tuple(n + 2 * (q_ - p) for n, q_ in zip(shape[1:], q, strict=True))

    near, far0 = [], []
    for f in nodes:
        lead = f.ndim - d
        padded = lattice.pad(f, 3 * p)
        near.append(_crop(padded, lead, (2 * p,) + tuple(3 * p - q_ for q_ in q), dom))
        # The carried copy: x from -p, trailing axis i from -q[i] - p, so that row a's
        # far ends f(x + a, y + s) are a static window of it after R - a shifts.
        far0.append(
            _crop(
                padded,
                lead,
                (2 * p,) + tuple(2 * p - q_ for q_ in q),
                (dom[0] + R,)
                + tuple(n + 2 * q_ + 2 * p for n, q_ in zip(shape[1:], q, strict=True)),
            )
        )

    top_down = jnp.asarray(plan.index[::-1].reshape(-1))
    rows_shape = (R + 1, len(plan.slots))

    def to_rows(x, fill):
        return jnp.take(x, top_down, axis=0, mode="fill", fill_value=fill).reshape(
            rows_shape + x.shape[1:]
        )

    bond_rows = []
    for b in bonds:
        if b is None:
            bond_rows.append(None)
            continue
        fill = False if b.dtype == jnp.bool_ else 0
        padded = lattice.pad(b, 2 * p, fill=fill)
        start = (p,) + tuple(2 * p - q_ for q_ in q)
        bond_rows.append(to_rows(_crop(padded, 1, start, dom), fill))
    const_rows = [to_rows(jnp.asarray(c), 0) for c in constants]

    def fill_of(how):
        return -jnp.inf if how == "max" else 0.0

    def combine(how):
        return jnp.maximum if how == "max" else jnp.add

    grid_start = (p,) + q
    # Accumulators: one per term, d per "div" term (its vector's components).
    acc_how = [how for how in reduce for _ in range(d if how == "div" else 1)]
    acc_index = np.cumsum([0] + [d if how == "div" else 1 for how in reduce])[:-1]

    def row(carry, xs):
        far_fields, near_acc, far_acc = carry
        rows_b, rows_c, unit = xs
        new_per_slot, terms_per_slot = [], []
        for j, s in enumerate(plan.slots):
            ends = []
            for f_near, f_far in zip(near, far_fields, strict=True):
                lead = f_near.ndim - d
                start = (R,) + tuple(p + c for c in s)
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
                slot_far = None
                for j, s in enumerate(plan.slots):
                    value = stacked[t][j] if c is None else unit[j, c] * stacked[t][j]
                    near_acc[i] = op(near_acc[i], _crop(value, 0, grid_start, shape))
                    if not near_only[t]:
                        # T(y): the far share of the bond at y - s, on far_dom.
                        shifted = _crop(value, 0, (0,) + tuple(p - c_ for c_ in s), far_dom)
                        slot_far = shifted if slot_far is None else op(slot_far, shifted)
                if slot_far is not None:
                    far_acc[i] = op(_shift_down(far_acc[i], 0, fill_of(how)), slot_far)
        far_fields = [_shift_down(f, f.ndim - d, 0) for f in far_fields]
        n_new = len(new_per_slot[0])
        ys = tuple(
            None
            if new_per_slot[0][i] is None
            else jnp.stack([new_per_slot[j][i] for j in range(len(plan.slots))])
            for i in range(n_new)
        )
        return (far_fields, near_acc, far_acc), ys

    dtype = lattice.spacing.dtype
    near_init = [jnp.full(shape, fill_of(how), dtype) for how in acc_how]
    far_init = [jnp.full(far_dom, fill_of(how), dtype) for how in acc_how]
    unit_rows = to_rows(jnp.asarray(lattice.unit_vectors, dtype), 0)
    (_, near_acc, far_acc), ys = lax.scan(
        row, (far0, near_init, far_init), (bond_rows, const_rows, unit_rows)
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
        other = _crop(other, 0, (p,) + tuple(q_ - p for q_ in q), shape)
        fields.append(own - other if how == "div" else combine(how)(own, other))
    out = []
    for t, how in enumerate(reduce):
        i = acc_index[t]
        out.append(jnp.stack(fields[i : i + d]) if how == "div" else fields[i])
    return new_bonds, tuple(out)
