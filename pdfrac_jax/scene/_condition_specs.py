"""The scene's condition sections: prescribed motion, tractions, no-fail regions, contact.
Quantities in SI units; types checked by `Spec`, value rules in each `validate`."""

import numpy as np

from .._conditions import AXES, KINDS, NORMALS
from ._schema import Spec, check_choice
from ._specs import ShapeSpec, build_time_function, check_time_keys, require


class MotionSpec(Spec):
    """Prescribed motion: the `components` (axes "x", "y") of the nodes in `region` follow
    a displacement (kind = "displacement", m) or a velocity (kind = "velocity", m/s).

    The value of held component c at reference position x and time t is
    (value[c] + gradient[c] . (x - reference)) f(t): `gradient` (one row of d numbers
    per held component, value per metre) makes a linear profile (a shear, a rotation);
    f is the time function (keys as for loads). From `release` (s) on, the components
    are free again. `name` labels its reaction force in the run file and figures.
    """

    section = "motion"
    region: ShapeSpec
    kind: str
    value: tuple[float, ...]
    components: tuple[str, ...] | None = None
    name: str = ""
    gradient: tuple[tuple[float, ...], ...] | None = None
    reference: tuple[float, ...] | None = None
    time_function: str = "constant"
    duration: float | None = None
    start: float = 0.0
    stop: float | None = None
    release: float | None = None

    def validate(self):
        check_choice("motion.kind", self.kind, KINDS)
        unit = "m" if self.kind == "displacement" else "m/s"
        require(
            all(np.isfinite(self.value)),
            f"motion.value = {list(self.value)!r} must be finite ({unit}).",
        )
        for axis in self.components or ():
            check_choice("motion.components[]", axis, AXES[:3])
        if self.gradient is not None:
            flat = [x for row in self.gradient for x in row]
            require(
                bool(np.all(np.isfinite(flat))),
                f"motion.gradient = {[list(r) for r in self.gradient]} must be finite.",
            )
        if self.release is not None:
            require(
                np.isfinite(self.release) and self.release > 0,
                f"motion.release = {self.release!r} must be a positive time (s); leave it out "
                "to hold the region for the whole run.",
            )
        check_time_keys(self, "motion")

    def axes(self, dim: int) -> tuple[int, ...]:
        names = self.components if self.components is not None else AXES[:dim]
        return tuple(AXES.index(a) for a in names)

    def check_dimension(self, dim: int, path: str) -> None:
        names = self.components if self.components is not None else AXES[:dim]
        for axis in names:
            require(
                AXES.index(axis) < dim,
                f"{path}.components names {axis!r}, which a {dim}D body does not have; "
                f"choose from {list(AXES[:dim])}.",
            )
        require(
            len(set(names)) == len(names),
            f"{path}.components = {list(names)} names an axis twice.",
        )
        require(
            len(self.value) == len(names),
            f"{path}.value = {list(self.value)} needs one number per held component {list(names)}.",
        )
        if self.gradient is not None:
            require(
                len(self.gradient) == len(names) and all(len(r) == dim for r in self.gradient),
                f"{path}.gradient needs one row of {dim} numbers (value per m) per held "
                f"component {list(names)}.",
            )
        if self.reference is not None:
            require(
                len(self.reference) == dim,
                f"{path}.reference = {list(self.reference)} needs {dim} coordinates (m).",
            )

    def values(self, points: np.ndarray, dim: int) -> np.ndarray:
        """[n_components, *grid]: value[c] + gradient[c] . (x - reference)."""
        base = np.asarray(self.value, dtype=np.float64)
        out = np.broadcast_to(
            base.reshape((-1,) + (1,) * dim), (len(base),) + points.shape[:-1]
        ).copy()
        if self.gradient is not None:
            ref = np.zeros(dim) if self.reference is None else np.asarray(self.reference)
            out += np.moveaxis((points - ref) @ np.asarray(self.gradient).T, -1, 0)
        return out

    def build_time_function(self):
        return build_time_function(self, "motion")


def motion_names(specs) -> list[str]:
    """Each [[motion]]'s name as the run file keeps it: its own, or motion<i>."""
    return [spec.name or f"motion{i}" for i, spec in enumerate(specs)]


def reaction_names(motions, impactors) -> list[str]:
    """The names of the reactions' rows: the motions', then the impactors' (their own,
    or impactor<i>)."""
    return motion_names(motions) + [s.name or f"impactor{i}" for i, s in enumerate(impactors)]


def check_reaction_names(motions, impactors) -> None:
    """Each row of the reactions is saved under its name: two alike are refused."""
    names = reaction_names(motions, impactors)
    for name in names:
        require(
            names.count(name) == 1,
            f"motion.name / impactor.name = {name!r} is given {names.count(name)} times; "
            "each reaction is saved under its name: make them unique.",
        )


class TractionSpec(Spec):
    """A traction `traction` (N/m^2, a vector) on the part of the body's boundary inside
    `region` whose outward normal is `normal` ("+x", "-x", "+y", "-y"), times a time
    function (keys as for loads). It is spread over the boundary nodes by their exposed
    grid faces, so its total (traction x edge length, N/m in 2D) does not change with
    grid.spacing (see `pdfrac_jax._conditions._traction`)."""

    section = "traction"
    region: ShapeSpec
    traction: tuple[float, ...]
    normal: str
    time_function: str = "constant"
    duration: float | None = None
    start: float = 0.0
    stop: float | None = None

    def validate(self):
        require(
            all(np.isfinite(self.traction)),
            f"traction.traction = {list(self.traction)!r} must be finite (N/m^2).",
        )
        check_choice("traction.normal", self.normal, NORMALS[:6])
        check_time_keys(self, "traction")

    def build_time_function(self):
        return build_time_function(self, "traction")


class NoFailSpec(Spec):
    """A no-fail region: bonds with an end on its nodes never degrade (near grips and
    loaded edges)."""

    section = "no_fail"
    region: ShapeSpec


class ContactSpec(Spec):
    """Penalty contact between nodes whose bond is broken or cut (`PenaltyContact`): a
    `[contact]` table turns it on. radius (m; default the grid spacing), stiffness (the
    penalty's curvature over the bond stiffness g''(0), in (0, 1])."""

    section = "contact"
    radius: float | None = None
    stiffness: float = 1.0

    def validate(self):
        require(
            self.radius is None or self.radius > 0,
            f"contact.radius = {self.radius!r} must be positive (m); omit it for the grid spacing.",
        )
        require(
            0 < self.stiffness <= 1,
            f"contact.stiffness = {self.stiffness!r} must lie in (0, 1] (a fraction of the "
            "bond stiffness g''(0); above 1 the stability limit no longer holds).",
        )


class ImpactorSpec(Spec):
    """A rigid disc that strikes the body (`RigidDisc`): centre (m) and velocity (m/s) at
    t = 0, radius (m); mass (kg/m, per unit thickness; omit it for a disc that keeps its
    velocity whatever the force); stiffness: its penalty spring over the lattice's
    largest stiffness rho omega_max^2 (the stability limit drops by sqrt(1 + stiffness)).
    `name` labels its row of the run file's reactions."""

    section = "impactor"
    center: tuple[float, ...]
    radius: float
    velocity: tuple[float, ...]
    mass: float | None = None
    stiffness: float = 0.25
    name: str = ""

    def validate(self):
        require(
            len(self.center) == len(self.velocity)
            and bool(np.all(np.isfinite([*self.center, *self.velocity]))),
            f"impactor.center = {list(self.center)} and velocity = {list(self.velocity)} "
            "need one finite number per axis (m, m/s).",
        )
        require(self.radius > 0, f"impactor.radius = {self.radius!r} must be positive (m).")
        require(
            self.mass is None or self.mass > 0,
            f"impactor.mass = {self.mass!r} must be positive (kg/m); omit it for a disc that "
            "keeps its velocity.",
        )
        require(
            0 < self.stiffness <= 4,
            f"impactor.stiffness = {self.stiffness!r} must lie in (0, 4] (a fraction of the "
            "lattice's largest stiffness; the time step shrinks by sqrt(1 + stiffness)).",
        )


def check_region_dimensions(scene, dim: int) -> None:
    """Every region has the body's dimension (a 2D rectangle in a 3D body is refused)."""
    regions = [
        (f"{section}[{i}].region", spec.region)
        for section in ("load", "motion", "traction", "no_fail")
        for i, spec in enumerate(getattr(scene, section))
    ] + [(f"initial.parts[{i}].region", p.region) for i, p in enumerate(scene.initial.parts)]
    for path, region in regions:
        got = region.build().dimension
        require(
            got == dim,
            f"{path} is {got}D in a {dim}D body; give its points {dim} coordinates "
            f"({'[x, y, z]' if dim == 3 else '[x, y]'}).",
        )
