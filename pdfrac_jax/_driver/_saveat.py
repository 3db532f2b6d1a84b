"""What a run saves, and at which steps."""

import equinox as eqx

from .._fields import FIELDS


class SaveAt(eqx.Module):
    """Which steps are saved and what is computed there (nothing else is).

    steps: step indices (sorted, unique, counted from the run's first step) at which
    `fields` (names of `pdfrac_jax.FIELDS`: "u", "v", "damage", "W", "Z") are saved;
    extra: further (steps, fields) schedules, for example damage alone every few steps.
    Energies (kinetic, elastic, damage, external work, residual, failure, process zone;
    J/m in 2D) are saved at every step of any schedule when `energies`.
    """

    steps: tuple[int, ...] = eqx.field(static=True)
    fields: tuple[str, ...] = eqx.field(static=True, default=("u", "damage"))
    energies: bool = eqx.field(static=True, default=True, kw_only=True)
    extra: tuple[tuple[tuple[int, ...], tuple[str, ...]], ...] = eqx.field(
        static=True, default=(), kw_only=True
    )

    def __check_init__(self):
        for steps, fields in ((self.steps, self.fields),) + self.extra:
            unknown = [f for f in fields if f not in FIELDS]
            if unknown:
                raise ValueError(f"SaveAt.fields: unknown {unknown}; choose from {tuple(FIELDS)}.")
            if list(steps) != sorted(set(steps)) or (steps and steps[0] < 0):
                raise ValueError("SaveAt.steps must be sorted, unique, non-negative step indices.")

    @property
    def all_steps(self) -> tuple[int, ...]:
        return tuple(sorted(set(self.steps).union(*(set(s) for s, _ in self.extra))))

    @property
    def all_fields(self) -> tuple[str, ...]:
        names = set(self.fields).union(*(set(f) for _, f in self.extra))
        return tuple(f for f in FIELDS if f in names)

    def fields_at(self, step: int) -> tuple[str, ...]:
        due = set(self.fields) if step in self.steps else set()
        for steps, fields in self.extra:
            if step in steps:
                due |= set(fields)
        return tuple(f for f in FIELDS if f in due)
