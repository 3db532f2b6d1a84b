"""Gradient-based calibration of C, beta and J to what the discrete lattice really does.

The closed forms of `_calibration` are continuum limits; on a lattice with m = eps/h = 3
they miss the moduli by ~7% and Gc by ~9%. Here the targets are the lattice's own
properties (`_effective`): shear modulus (lambda = mu for bond-based models), fracture
energy across a straight line along x with the energy a bond really takes when it fails,
and optionally the uniaxial strength. Parameters are optimised in log form with optax
(Adam); losses are relative. C and beta enter mu and Gc by scaling, so they start from
the exact scaling solution for the initial J; with a strength target, J's exponents are
what can move the strength at fixed mu and Gc.
"""

import dataclasses
import time
import tomllib

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
import tomli_w

from .._closed_form import bond_energy_for, bond_stiffness_for, check_poisson
from .._degradation import AbstractDegradation, InstantBreak
from .._errors import SceneError
from .._influence import LinearInfluence, PowerInfluence
from .._model import Model
from .._stability import wave_speeds
from ..scene import POTENTIALS, GridSpec, MaterialSpec, ModelSpec, Spec
from ._lattice_properties import (
    effective_properties,
    elasticity_tensor,
    horizon_bound,
    horizon_for_strength,
    lattice_fracture_energy,
    moduli_from_tensor,
    patch_lattice,
    uniaxial_strength,
)


class CalibrationError(SceneError):
    """The targets cannot be met by this model on this lattice."""


@dataclasses.dataclass(frozen=True)
class CalibrationResult:
    model: Model
    C_plus: float
    bond_stiffness: float
    influence_exponents: tuple[float, float]
    achieved: dict
    targets: dict
    loss_history: np.ndarray
    steps: int
    wall_time: float


def _build(params, potential, density, degradation):
    logC, logk, loga, logb = params
    C, k = jnp.exp(logC), jnp.exp(logk)
    pot = POTENTIALS[potential].component(C, k)
    return Model(pot, density, PowerInfluence(jnp.exp(loga), jnp.exp(logb)), degradation)


def _lattice_properties(model, lattice, with_strength):
    C = elasticity_tensor(model, lattice)
    props = moduli_from_tensor(C)
    props["fracture_energy"] = lattice_fracture_energy(model, lattice)
    props["p_wave_speed"], props["s_wave_speed"] = wave_speeds(C, model.density)
    if with_strength:
        props["strength"] = uniaxial_strength(model, lattice, samples=801)
    return props


def calibrate_lattice(
    *,
    shear_modulus: float,
    fracture_energy: float,
    density: float,
    spacing: float,
    horizon: float,
    strength: float | None = None,
    poisson_ratio: float | None = None,
    potential: str = "exponential",
    degradation: AbstractDegradation | None = None,
    fit_influence: bool = True,
    isotropic: bool = True,
    steps: int = 1500,
    learning_rate: float = 0.03,
    tolerance: float = 2e-3,
    regularisation: float = 1e-5,
    dim: int = 2,
) -> CalibrationResult:
    """Fit C^+, g''(0) and J = (1 - s^a)^b so that the dim-D lattice (h, eps) hits the
    targets (the square lattice in 2D, the cubic one in 3D).

    Targets: shear modulus (Pa), fracture energy (J/m^2), optional strength (Pa), and with
    `isotropic` (needs fit_influence) C_1111 = lambda + 2 mu, so that the P-wave along the
    lattice axes has the isotropic speed (the square lattice is otherwise stiffer along its
    axes: +4% in C_1111 at m = 3 with J = 1 - s). In 3D the fracture energy is across a
    plane normal to y (J/m^2). Raises CalibrationError when a target is
    missed by more than `tolerance` (relative) after the fit, naming what was reached.
    """
    degradation = InstantBreak(3.0) if degradation is None else degradation
    check_poisson(poisson_ratio, dim)
    dtype = jnp.float64 if jax.config.read("jax_enable_x64") else jnp.float32
    lattice = patch_lattice(spacing, horizon, dim, dtype=dtype)
    rho = jnp.asarray(density, dtype)
    targets = {"shear_modulus": shear_modulus, "fracture_energy": fracture_energy}
    if strength is not None:
        targets["strength"] = strength
    if isotropic and fit_influence:
        targets["isotropy"] = 1.0
    with_strength = strength is not None

    # Exact scaling start: mu is proportional to g''(0), Gc to C^+ for fixed J.
    p0 = jnp.zeros(4, dtype)
    probe = _lattice_properties(_build(p0, potential, rho, degradation), lattice, False)
    logC = jnp.log(fracture_energy / probe["fracture_energy"])
    params = p0.at[0].set(logC)
    probe = _lattice_properties(_build(params, potential, rho, degradation), lattice, False)
    params = params.at[1].set(jnp.log(shear_modulus / probe["shear_modulus"]))

    def loss_fn(p):
        props = _lattice_properties(_build(p, potential, rho, degradation), lattice, with_strength)
        loss = sum((props[k] / v - 1.0) ** 2 for k, v in targets.items())
        return loss + regularisation * (p[2] ** 2 + p[3] ** 2)

    optimiser = optax.adam(learning_rate)
    mask = jnp.asarray([1.0, 1.0, float(fit_influence), float(fit_influence)], dtype)

    @eqx.filter_jit
    def update(p, state):
        loss, grad = jax.value_and_grad(loss_fn)(p)
        # optax's bias correction mixes int32 counts with floats: allow standard promotion.
        with jax.numpy_dtype_promotion("standard"):
            upd, state = optimiser.update(grad * mask, state, p)
        return optax.apply_updates(p, upd), state, loss

    t0 = time.perf_counter()
    state = optimiser.init(params)
    history = []
    best = (np.inf, params)
    for _ in range(steps):
        params, state, loss = update(params, state)
        history.append(float(loss))
        if history[-1] < best[0]:
            best = (history[-1], params)
        if history[-1] < 1e-14:
            break
    params = best[1]
    model = _build(params, potential, rho, degradation)
    achieved = {k: float(v) for k, v in _lattice_properties(model, lattice, True).items()}
    wall = time.perf_counter() - t0
    missed = {
        k: achieved[k] / v - 1 for k, v in targets.items() if abs(achieved[k] / v - 1) > tolerance
    }
    if missed:
        detail = ", ".join(
            f"{k}: target {targets[k]:.4g}, reached {achieved[k]:.4g}" for k in missed
        )
        raise CalibrationError(
            f"calibration did not reach the targets on this lattice (h = {spacing}, eps = "
            f"{horizon}): {detail}. For the strength, the seed's horizon bound "
            "eps <= Gc E / (pi sigma_F^2) and this lattice's strength scaling ~ 1/sqrt(eps) "
            "tell which horizon can carry it."
        )
    C_plus = float(model.potential.C_plus)
    return CalibrationResult(
        model=model,
        C_plus=C_plus,
        bond_stiffness=float(model.potential.curvature_at_zero()),
        influence_exponents=(float(jnp.exp(params[2])), float(jnp.exp(params[3]))),
        achieved=achieved,
        targets=targets,
        loss_history=np.asarray(history),
        steps=len(history),
        wall_time=wall,
    )


# ---- calibration jobs (`pdfrac calibrate TARGET.toml`) --------------------------------------
class FitSpec(Spec):
    """How to fit: fit J's exponents or keep J = 1 - s, isotropy target, optimiser settings."""

    section = "fit"
    fit_influence: bool = True
    isotropic: bool | None = None  # default: True unless a strength is targeted
    steps: int = 1500
    learning_rate: float = 0.03
    tolerance: float = 2e-3

    def validate(self):
        if self.steps < 1:
            raise SceneError(f"fit.steps = {self.steps} must be >= 1 (Adam steps).")
        for name in ("learning_rate", "tolerance"):
            if not getattr(self, name) > 0:
                raise SceneError(f"fit.{name} = {getattr(self, name)!r} must be positive.")


class CalibrationTarget(Spec):
    """A calibration job: the material (with its source), the lattice, the model choices."""

    section = "scene"
    what = "the calibration target"
    material: MaterialSpec
    grid: GridSpec
    source: str
    title: str = ""
    dimension: int = 2  # 3: fit the cubic lattice (a bond-based 3D solid, nu = 1/4)
    model: ModelSpec = ModelSpec()
    fit: FitSpec = FitSpec()

    def validate(self):
        if self.dimension not in (2, 3):
            raise SceneError(
                f"dimension = {self.dimension!r}: fit the square lattice (2) or the cubic one (3)."
            )
        check_poisson(self.material.poisson_ratio, self.dimension)

    @classmethod
    def from_toml(cls, path: str) -> "CalibrationTarget":
        """A calibration job from its TOML file (see calibration/)."""
        try:
            with open(path, "rb") as f:
                data = tomllib.load(f)
        except OSError as exc:
            raise SceneError(
                f"calibration target {path!r} cannot be read: {exc.strerror}."
            ) from None
        except tomllib.TOMLDecodeError as exc:
            raise SceneError(f"calibration target {path!r} does not parse: {exc}") from None
        return cls.from_dict(data)


def run_calibration(target: CalibrationTarget) -> tuple[CalibrationResult, str, str]:
    """Fit the target; return the result, a scene fragment (TOML) and a text report."""
    m, g, fit = target.material, target.grid, target.fit
    dim = target.dimension
    mu = m.shear(dim)
    isotropic = fit.isotropic if fit.isotropic is not None else m.strength is None
    result = calibrate_lattice(
        shear_modulus=mu,
        fracture_energy=m.fracture_energy,
        density=m.density,
        spacing=g.spacing,
        horizon=g.horizon,
        strength=m.strength,
        poisson_ratio=m.poisson_ratio,
        potential=target.model.potential,
        degradation=target.model.build_degradation(),
        fit_influence=fit.fit_influence,
        isotropic=isotropic,
        steps=fit.steps,
        learning_rate=fit.learning_rate,
        tolerance=fit.tolerance,
        dim=dim,
    )
    a, b = result.influence_exponents
    model_section = target.model.to_dict()
    model_section.update(
        influence="power",
        influence_exponents=[a, b],
        bond_energy=result.C_plus,
        bond_stiffness=result.bond_stiffness,
    )
    fragment = (
        f"# pdfrac calibrate: {target.title or 'calibration'}\n"
        f"# source: {target.source}\n"
        f"# fitted to the {'3D ' if dim == 3 else ''}lattice h = {g.spacing} m, eps = "
        f"{g.horizon} m; use with this [grid].\n"
        + tomli_w.dumps({"grid": g.to_dict(), "material": m.to_dict(), "model": model_section})
    )
    # Continuum closed form with J = 1 - s (= the fit family at a = b = 1) on the same lattice.
    J = LinearInfluence()
    C0 = float(bond_energy_for(m.fracture_energy, J, dim))
    k0 = float(bond_stiffness_for(mu, J, dim))
    closed = _build(
        jnp.log(jnp.asarray([C0, k0, 1.0, 1.0])),
        target.model.potential,
        jnp.asarray(m.density),
        target.model.build_degradation(),
    )
    before = {
        k: float(v)
        for k, v in effective_properties(closed, g.spacing, g.horizon, dim).items()
        if k != "tensor"
    }
    c_s = float(np.sqrt(mu / m.density))
    c_p = float(np.sqrt(3 * mu / m.density))
    rows = [
        ("shear modulus (Pa)", mu, before["shear_modulus"], result.achieved["shear_modulus"]),
        ("C_1111 (Pa)", 3 * mu, before["C1111"], result.achieved["C1111"]),
        (
            "P-wave speed along x (m/s)",
            c_p,
            before["p_wave_speed"],
            result.achieved["p_wave_speed"],
        ),
        ("S-wave speed (m/s)", c_s, before["s_wave_speed"], result.achieved["s_wave_speed"]),
        (
            "fracture energy (J/m^2)",
            m.fracture_energy,
            before["fracture_energy"],
            result.achieved["fracture_energy"],
        ),
        (
            "strength (Pa)",
            m.strength or float("nan"),
            before["strength"],
            result.achieved["strength"],
        ),
    ]
    lines = [
        f"calibration: {target.title}",
        f"source: {target.source}",
        f"lattice: {'3D, ' if dim == 3 else ''}h = {g.spacing} m, eps = {g.horizon} m "
        f"(m = {g.horizon / g.spacing:.3g})",
        f"fitted: C+ = {result.C_plus:.6g} J/m^2, g''(0) = {result.bond_stiffness:.6g} J/m^3, "
        f"J = (1 - s^{a:.4f})^{b:.4f}",
        f"optimiser: {result.steps} Adam steps, final loss {result.loss_history[-1]:.3g}, "
        f"{result.wall_time:.1f} s",
        "",
        f"{'property':<28}{'target':>14}{'closed form':>14}{'(err)':>9}{'fitted':>14}{'(err)':>9}",
    ]
    for name, want, old, new in rows:
        lines.append(
            f"{name:<28}{want:>14.5g}{old:>14.5g}{(old / want - 1) * 100:>8.2f}%"
            f"{new:>14.5g}{(new / want - 1) * 100:>8.2f}%"
        )
    if m.strength is not None:
        E = 8.0 * mu / 3.0 if dim == 2 else 2.5 * mu  # bond-based: nu = 1/3 (2D), 1/4 (3D)
        lines.append(
            f"strength {m.strength:.4g} Pa: seed's horizon bound eps <= Gc E/(pi sigma_F^2) = "
            f"{horizon_bound(m.fracture_energy, E, m.strength):.4g} m; the continuum closed "
            f"form (J = 1 - s) has this strength at eps = "
            f"{horizon_for_strength(closed, m.strength, dim):.4g} m"
        )
    lines.append(
        "(closed form: the seed's continuum formulas with J = 1 - s, standard moduli;"
        " fracture energy with the energy a bond takes at failure)"
    )
    return result, fragment, "\n".join(lines)
