"""The pure-functional simulation state: node fields, bond-pair history, time and energy sums."""

import equinox as eqx
from jaxtyping import Array, Bool, Float, Int


class State(eqx.Module):
    """Everything that evolves. Update with `eqx.tree_at`; never mutate.

    u (m), v (m/s), a (m/s^2): node fields [d, *grid];
    intact: bond exists and has not failed, [n_offsets, *grid];
    history: the degradation law's per-bond history (None for laws without one);
    time (s) = step x dt, step; external_work and damage_energy: accumulated external work of the
    body force and energy removed by degrading bonds (J/m in 2D), up to the end of the
    last `advance` call; pending_external_work and pending_damage_energy: the per-node
    contributions of the steps since then (J/m in 2D per node; `advance` folds them into
    the totals, so the step itself needs no reduction); reference_energy: K + E + D at
    t = 0; nonfinite_step: -1, or the step at which the state was found non-finite
    (`advance` checks at the end of each call; `solve` then locates the first bad step).
    impactor_displacement (m, of each rigid impactor's centre from its start),
    impactor_velocity (m/s), impactor_force (what it exerts on the body, N/m in 2D):
    [n_impactors, d], or None without impactors.
    """

    u: Float[Array, "dim *grid"]
    v: Float[Array, "dim *grid"]
    a: Float[Array, "dim *grid"]
    intact: Bool[Array, "bonds *grid"]
    history: Float[Array, "bonds *grid"] | None
    time: Float[Array, ""]
    step: Int[Array, ""]
    external_work: Float[Array, ""]
    damage_energy: Float[Array, ""]
    pending_external_work: Float[Array, "*grid"]
    pending_damage_energy: Float[Array, "*grid"]
    reference_energy: Float[Array, ""]
    nonfinite_step: Int[Array, ""]
    impactor_displacement: Float[Array, "impactors dim"] | None = None
    impactor_velocity: Float[Array, "impactors dim"] | None = None
    impactor_force: Float[Array, "impactors dim"] | None = None
