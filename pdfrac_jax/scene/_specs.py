"""The typed sections of a scene. All quantities in SI units (m, s, kg, Pa, J/m^2, N/m^3).

Types are checked by `Spec` (see `_schema`); each section's `validate` holds its value
rules. Component names (potential, influence, degradation, time function, shape) are
looked up in `_registry`.
"""

import numpy as np

from .._closed_form import check_poisson, shear_from_youngs
from .._errors import SceneError
from .._geometry import AbstractCrack, AbstractShape, ShapeDifference, ShapeUnion
from ._registry import (
    DEGRADATIONS,
    INFLUENCES,
    POTENTIALS,
    PRECRACK_KEYS,
    PRECRACKS,
    SHAPES,
    TIME_FUNCTIONS,
    entry,
)
from ._schema import Spec, check_choice


def require(condition: bool, message: str) -> None:
    if not condition:
        raise SceneError(message)


def check_positive(path: str, value, unit: str, hint: str = "") -> None:
    require(
        value is not None and np.isfinite(value) and value > 0,
        f"{path} = {value!r} must be a positive number ({unit}).{' ' + hint if hint else ''}",
    )


class ShapeSpec(Spec):
    """A primitive, in m: shape = "rectangle" or "box" (lower, upper corners, 2 or 3
    coordinates), "circle" or "sphere" (center, radius), or "cylinder" (3D: center of
    its mid-plane, axis direction, radius, length)."""

    section = "shape"
    shape: str
    lower: tuple[float, ...] | None = None
    upper: tuple[float, ...] | None = None
    center: tuple[float, ...] | None = None
    radius: float | None = None
    axis: tuple[float, ...] | None = None
    length: float | None = None

    def validate(self):
        self.build()

    def build(self) -> AbstractShape:
        return entry(SHAPES, "shape", self.shape, self, self.section + ".").build(self)


class BodySpec(ShapeSpec):
    """The material region: a primitive, plus `add`ed primitives, minus `subtract`ed ones."""

    section = "body"
    add: tuple[ShapeSpec, ...] = ()
    subtract: tuple[ShapeSpec, ...] = ()

    def build(self) -> AbstractShape:
        base = super().build()
        if self.add:
            base = ShapeUnion(base, *(s.build() for s in self.add))
        for s in self.subtract:
            base = ShapeDifference(base, s.build())
        return base


class GridSpec(Spec):
    """Node spacing h and horizon eps (m)."""

    section = "grid"
    spacing: float
    horizon: float

    def validate(self):
        check_positive("grid.spacing", self.spacing, "m")
        check_positive("grid.horizon", self.horizon, "m")
        require(
            self.horizon > self.spacing,
            f"grid.horizon = {self.horizon!r} m must exceed grid.spacing = {self.spacing!r} m, or "
            "no bond exists; the seed uses horizon = 3 * spacing.",
        )


class PrecrackSpec(Spec):
    """A pre-crack (m); the bonds that cross it are removed at t = 0. In 2D a segment
    (start, end); in 3D a flat rectangle (lower, upper: corners equal in one coordinate),
    a flat polygon (vertices, in order around it) or a disc (center, normal, radius)."""

    section = "precrack"
    start: tuple[float, ...] | None = None
    end: tuple[float, ...] | None = None
    lower: tuple[float, ...] | None = None
    upper: tuple[float, ...] | None = None
    vertices: tuple[tuple[float, ...], ...] | None = None
    center: tuple[float, ...] | None = None
    normal: tuple[float, ...] | None = None
    radius: float | None = None

    def validate(self):
        self.build()

    def kind(self) -> str:
        """Which crack the keys describe (an entry of `PRECRACKS`); refused in one line
        naming the odd key."""
        given = [
            k
            for k in dict.fromkeys(sum(PRECRACK_KEYS.values(), ()))
            if getattr(self, k) is not None
        ]
        best = max(PRECRACK_KEYS, key=lambda kind: len(set(given) & set(PRECRACK_KEYS[kind])))
        keys = PRECRACK_KEYS[best]
        extra = [k for k in given if k not in keys]
        missing = [k for k in keys if k not in given]
        if not extra and not missing:
            return best
        forms = "; ".join(f"{kind}: {', '.join(ks)}" for kind, ks in PRECRACK_KEYS.items())
        if extra:
            with_ = ", ".join(k for k in given if k in keys) or "nothing"
            problem = f"precrack.{extra[0]} does not go with {with_} (a {best})"
        else:
            problem = f"precrack.{missing[0]} is missing (a {best} needs {', '.join(keys)})"
        raise SceneError(f"{problem}; give the keys of one kind of crack ({forms}).")

    def describe(self) -> str:
        """The crack as a message names it: "from [..] to [..]", "(disc center [..], ...)"."""
        kind = self.kind()
        if kind == "segment":
            return f"from {list(self.start)} to {list(self.end)}"
        keys = ", ".join(f"{k} {_plain_list(getattr(self, k))}" for k in PRECRACK_KEYS[kind])
        return f"({kind} {keys})"

    def build(self) -> AbstractCrack:
        return PRECRACKS[self.kind()].build(self)


class MaterialSpec(Spec):
    """Elastic and fracture properties (give youngs_modulus or shear_modulus)."""

    section = "material"
    fracture_energy: float
    density: float
    youngs_modulus: float | None = None
    shear_modulus: float | None = None
    poisson_ratio: float | None = None
    strength: float | None = None  # Pa; a calibration target (not used by a run)

    def validate(self):
        check_positive(
            "material.fracture_energy", self.fracture_energy, "J/m^2", "Gc of glass ~ 135."
        )
        check_positive("material.density", self.density, "kg/m^3")
        require(
            (self.youngs_modulus is None) != (self.shear_modulus is None),
            "material: give exactly one of youngs_modulus or shear_modulus (Pa).",
        )
        if self.youngs_modulus is not None:
            check_positive("material.youngs_modulus", self.youngs_modulus, "Pa")
        else:
            check_positive("material.shear_modulus", self.shear_modulus, "Pa")
        if self.strength is not None:
            check_positive("material.strength", self.strength, "Pa")

    def shear(self, dim: int) -> float:
        check_poisson(self.poisson_ratio, dim)
        if self.shear_modulus is not None:
            return self.shear_modulus
        return shear_from_youngs(self.youngs_modulus, dim)


class ModelSpec(Spec):
    """Potential, influence function, degradation law and calibration convention.

    influence: "linear" (1 - s), "constant", "polynomial" ((1 - s^2)^influence_exponent) or
    "power" ((1 - s^a)^b, influence_exponents = [a, b], what `pdfrac calibrate` fits).
    degradation: "instant_break" (at break_ratio r_c), "max_strain" (from onset_ratio to
    break_ratio r_c), "time_integrated" (failure_integral in m^(1/2) s), "elastic" (none).
    bond_energy (C^+, J/m^2) and bond_stiffness (g''(0), J/m^3) override the closed-form
    calibration from the material when given.
    """

    section = "model"
    potential: str = "exponential"
    compression_ratio: float = 10.0
    influence: str = "linear"
    influence_exponent: float = 2.0
    influence_exponents: tuple[float, float] = (1.0, 1.0)
    degradation: str = "instant_break"
    break_ratio: float = 3.0
    onset_ratio: float = 1.0
    failure_integral: float | None = None
    moduli_convention: str = "standard"
    bond_energy: float | None = None
    bond_stiffness: float | None = None

    def validate(self):
        entry(POTENTIALS, "potential", self.potential, self, "model.")
        self.build_influence()
        check_choice("model.moduli_convention", self.moduli_convention, ("standard", "seed"))
        check_positive("model.compression_ratio", self.compression_ratio, "-")
        if self.degradation == "time_integrated":
            check_positive("model.failure_integral", self.failure_integral, "m^(1/2) s")
        for name in ("bond_energy", "bond_stiffness"):
            if getattr(self, name) is not None:
                check_positive(f"model.{name}", getattr(self, name), "SI")
        self.build_degradation()

    def build_influence(self):
        return entry(INFLUENCES, "influence", self.influence, self, "model.").build(self)

    def build_degradation(self):
        return entry(DEGRADATIONS, "degradation", self.degradation, self, "model.").build(self)

    def build_potential(self, C_plus, stiffness, dtype=None):
        """The potential with asymptote C^+ (J/m^2) and g''(0) = stiffness (J/m^3)."""
        return entry(POTENTIALS, "potential", self.potential, self, "model.").build(
            self, C_plus=C_plus, curvature=stiffness, dtype=dtype
        )


def check_time_keys(spec, path: str) -> None:
    """The time-function keys of a load, motion or traction (time_function, duration,
    start, stop): values checked with their own path, then the function built."""
    if spec.time_function == "ramp" and spec.duration is not None:
        check_positive(f"{path}.duration", spec.duration, "s", f"ramp time of the {path}.")
    if spec.time_function in ("pulse", "step") and spec.stop is not None:
        require(
            spec.stop > spec.start,
            f"{path}.stop = {spec.stop!r} must be later than its start = {spec.start!r} (s).",
        )
    build_time_function(spec, path)


def build_time_function(spec, path: str):
    return entry(TIME_FUNCTIONS, "time_function", spec.time_function, spec, path + ".").build(spec)


class LoadSpec(Spec):
    """Body force `force` (N/m^3) on the nodes in `region`, times a time function.

    time_function: "constant", "ramp" (duration), or "pulse" (1 from start to stop;
    "step" is its former name), times in s.
    """

    section = "load"
    region: ShapeSpec
    force: tuple[float, ...]
    time_function: str = "constant"
    duration: float | None = None
    start: float = 0.0
    stop: float | None = None

    def validate(self):
        require(
            all(np.isfinite(self.force)),
            f"load.force = {list(self.force)!r} must be finite (N/m^3).",
        )
        check_time_keys(self, "load")

    def build_time_function(self):
        return build_time_function(self, "load")


class PartSpec(Spec):
    """An initial velocity (m/s) of the nodes in `region` (an impactor, a thrown part)."""

    section = "initial.parts"
    region: ShapeSpec
    velocity: tuple[float, ...]

    def validate(self):
        require(
            bool(np.all(np.isfinite(self.velocity))),
            f"initial.parts.velocity = {list(self.velocity)!r} must be finite (m/s).",
        )


class InitialSpec(Spec):
    """Uniform initial velocity (m/s), affine initial displacement u = grad_u . x (m), and
    the initial velocities of parts (`[[initial.parts]]`: region and velocity; there
    they replace the uniform one)."""

    section = "initial"
    velocity: tuple[float, ...] | None = None
    displacement_gradient: tuple[tuple[float, ...], ...] | None = None
    parts: tuple[PartSpec, ...] = ()

    def validate(self):
        for name in ("velocity", "displacement_gradient"):
            value = getattr(self, name)
            if value is not None:
                flat = np.hstack([np.ravel(v) for v in value]) if value else np.zeros(0)
                require(
                    bool(np.all(np.isfinite(flat))),
                    f"initial.{name} = {_plain_list(value)} must be finite.",
                )

    def check_dimension(self, dim: int) -> None:
        if self.velocity is not None:
            require(
                len(self.velocity) == dim,
                f"initial.velocity = {_plain_list(self.velocity)} needs {dim} components "
                f"(m/s), one per axis of the {dim}D body.",
            )
        if self.displacement_gradient is not None:
            G = self.displacement_gradient
            require(
                len(G) == dim and all(len(row) == dim for row in G),
                f"initial.displacement_gradient = {_plain_list(G)} must be a {dim} x {dim} "
                "matrix (a list of rows), the gradient of u for the body's dimension.",
            )
        for i, part in enumerate(self.parts):
            require(
                len(part.velocity) == dim,
                f"initial.parts[{i}].velocity = {list(part.velocity)} needs {dim} components "
                "(m/s).",
            )


def _plain_list(value):
    return [_plain_list(v) for v in value] if isinstance(value, tuple | list) else value
