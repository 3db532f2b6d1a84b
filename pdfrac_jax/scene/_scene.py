"""The Scene: one typed, validated description of a run, and its one build into a Setup."""

import tomllib
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import tomli_w

from .._closed_form import bond_energy_for, bond_stiffness_for, check_poisson
from .._contact import stability_limit
from .._driver import SaveAt, Setup
from .._errors import SceneError
from .._initial import initial_state
from .._lattice import build_lattice
from .._loads import BodyForce
from .._model import Model
from .._stability import stable_time_step
from .._stepper import Simulation
from ._condition_specs import (
    ContactSpec,
    ImpactorSpec,
    MotionSpec,
    NoFailSpec,
    TractionSpec,
    check_reaction_names,
    check_region_dimensions,
)
from ._conditions_build import (
    build_contact,
    build_impactors,
    build_motions,
    build_no_fail,
    build_tractions,
    part_velocities,
    region_nodes,
)
from ._presets import PRESETS, apply_preset, preset_load_changes, preset_refusal
from ._schedule import OutputSpec, check_counts
from ._schema import Spec, check_choice
from ._size import check_size
from ._specs import (
    BodySpec,
    GridSpec,
    InitialSpec,
    LoadSpec,
    MaterialSpec,
    ModelSpec,
    PrecrackSpec,
    require,
)
from ._time import TimeSpec, check_quasi_static, time_step, warn_inexact_times


class Scene(Spec):
    """Everything that defines a run: geometry, material, model, loads, time span, saves
    and precision. Build the run with `build()`; read and write TOML with `from_toml`
    and `to_toml`."""

    section = "scene"
    grid: GridSpec
    body: BodySpec
    material: MaterialSpec
    time: TimeSpec
    model: ModelSpec = ModelSpec()
    precrack: tuple[PrecrackSpec, ...] = ()
    load: tuple[LoadSpec, ...] = ()
    motion: tuple[MotionSpec, ...] = ()
    traction: tuple[TractionSpec, ...] = ()
    no_fail: tuple[NoFailSpec, ...] = ()
    contact: ContactSpec | None = None
    impactor: tuple[ImpactorSpec, ...] = ()
    initial: InitialSpec = InitialSpec()
    output: OutputSpec = OutputSpec()
    precision: str = "float32"
    title: str = ""
    preset: str = ""

    def validate(self):
        check_choice("precision", self.precision, ("float32", "float64"))
        if self.preset:
            check_choice("preset", self.preset, tuple(PRESETS))
        shape = self.body.build()
        check_poisson(self.material.poisson_ratio, shape.dimension)
        lower, upper = shape.bounds()
        h = self.grid.spacing
        for i, spec in enumerate(self.precrack):
            crack = spec.build()
            crack.check_inside(shape, h, f"precrack[{i}]")
            require(
                bool(np.any(shape.contains(crack.sample_points(h / 4)))),
                f"precrack[{i}] {spec.describe()} lies wholly outside the material (in a "
                "hole or beyond the body), so it cuts no bond; move it into the material "
                "or remove it.",
            )
        check_region_dimensions(self, shape.dimension)
        for i, load in enumerate(self.load):
            require(
                len(load.force) == shape.dimension,
                f"load[{i}].force = {list(load.force)} needs {shape.dimension} components (N/m^3).",
            )
        for i, motion in enumerate(self.motion):
            motion.check_dimension(shape.dimension, f"motion[{i}]")
        check_reaction_names(self.motion, self.impactor)
        for i, traction in enumerate(self.traction):
            require(
                len(traction.traction) == shape.dimension,
                f"traction[{i}].traction = {list(traction.traction)} needs {shape.dimension} "
                "components (N/m^2).",
            )
            require(
                "xyz".index(traction.normal[1]) < shape.dimension,
                f"traction[{i}].normal = {traction.normal!r}: a {shape.dimension}D body has "
                f"no {traction.normal[1]} axis.",
            )
        self.initial.check_dimension(shape.dimension)
        check_quasi_static(self)
        require(
            not (self.motion and self.initial.velocity is not None),
            "initial.velocity (a uniform velocity: the frame the state moves in) cannot be "
            "combined with [[motion]]; give the moving part its velocity with "
            "[[initial.parts]] instead.",
        )
        require(
            min(u - lo for lo, u in zip(lower, upper, strict=True)) >= h,
            f"the body ({tuple(lower)}..{tuple(upper)}) is thinner than grid.spacing = {h}.",
        )

    # ---- TOML -------------------------------------------------------------------------
    @classmethod
    def from_toml(cls, path_or_text: str) -> "Scene":
        """A scene from a TOML file path or TOML text.

        Raises:
            SceneError: the file cannot be read, does not parse, or the scene is invalid.
        """
        text = path_or_text
        if "\n" not in path_or_text and path_or_text.endswith(".toml"):
            try:
                with open(path_or_text, "rb") as f:
                    text = f.read().decode()
            except (OSError, UnicodeDecodeError) as exc:
                reason = exc.strerror if isinstance(exc, OSError) else "not UTF-8 text"
                raise SceneError(f"scene file {path_or_text!r} cannot be read: {reason}.") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise SceneError(f"scene TOML does not parse: {exc}") from None
        return cls.from_dict(data)

    def to_toml(self) -> str:
        return tomli_w.dumps(self.to_dict())

    # ---- building ---------------------------------------------------------------------
    @property
    def dtype(self):
        if self.precision == "float64" and not jax.config.read("jax_enable_x64"):
            raise SceneError(
                "precision = 'float64' needs 64-bit JAX: call "
                "jax.config.update('jax_enable_x64', True) before building (the pdfrac CLI does)."
            )
        return jnp.float64 if self.precision == "float64" else jnp.float32

    def _model(self, dim: int, dtype) -> Model:
        m = self.model
        influence = m.build_influence()
        C_plus = m.bond_energy
        if C_plus is None:
            C_plus = float(bond_energy_for(self.material.fracture_energy, influence, dim))
        stiffness = m.bond_stiffness
        if stiffness is None:
            mu = self.material.shear(dim)
            stiffness = float(bond_stiffness_for(mu, influence, dim, m.moduli_convention))
        return Model(
            potential=m.build_potential(C_plus, stiffness, dtype),
            density=jnp.asarray(self.material.density, dtype),
            influence=influence,
            degradation=m.build_degradation(),
            contact=build_contact(self.contact, self.grid.spacing, dtype),
        )

    def _initial_fields(self, points: np.ndarray, material: np.ndarray):
        """(u0, v0) arrays [d, *grid] from [initial] (None where not given), v0 relative
        to the frame moving with initial.velocity."""
        u0 = v0 = None
        # A uniform initial velocity is the frame's (Simulation.frame_velocity): the state's
        # velocity relative to it starts at zero.
        if self.initial.displacement_gradient is not None:
            G = np.asarray(self.initial.displacement_gradient, dtype=np.float64)
            u0 = np.moveaxis(points @ G.T, -1, 0)
        if self.initial.parts:
            v0 = part_velocities(self.initial, points, material)
        return u0, v0

    def _saveat(self, dt: float, n_steps: int) -> SaveAt:
        out = self.output
        return SaveAt(
            steps=tuple(int(s) for s in out.steps(dt, n_steps)),
            fields=out.fields,
            energies=out.energies,
            extra=tuple((tuple(int(s) for s in x.steps(dt, n_steps)), x.fields) for x in out.extra),
        )

    def build(self) -> Setup:
        """The run this scene describes: the one place where a scene is read.

        Returns:
            A Setup: the Simulation (model, lattice, loads, dt), the initial State, the
            SaveAt, n_steps, dt and its stability limit dt_limit (s), node coordinates.

        Raises:
            SceneError: float64 without 64-bit JAX, or dt above the stability limit.
        """
        if self.preset:  # the Setup keeps the scene as run, the preset applied
            scene = apply_preset(self, self.preset)
            for line in preset_load_changes(self, scene, self.preset):
                warnings.warn(line, stacklevel=2)
            try:
                return scene.build()
            except SceneError as exc:
                raise preset_refusal(self.preset, exc) from None
        dtype = self.dtype
        check_size(self, dtype)  # before allocating or compiling anything
        lattice = build_lattice(
            self.body.build(),
            self.grid.spacing,
            self.grid.horizon,
            tuple(c.build() for c in self.precrack),
            dtype=dtype,
        )
        model = self._model(lattice.dim, dtype)
        dt_limit = float(stable_time_step(model, lattice))
        points, material = lattice.node_points(), np.asarray(lattice.material)
        impactors = build_impactors(
            self.impactor, self.motion, points, material, model, dt_limit, dtype
        )
        dt_limit = stability_limit(dt_limit, impactors, model.density)
        dt = time_step(self, dt_limit)
        n_steps = 0 if self.time.quasi_static else int(np.ceil(self.time.end / dt - 1e-9))
        require(
            n_steps >= 1 or self.time.quasi_static,
            f"time.end = {self.time.end:.6g} s is shorter than one time step (dt = {dt:.4g} s): "
            "the run would take no step; give time.end >= dt.",
        )
        check_counts(self, dt, n_steps)  # before any save schedule is built
        loads = []
        for spec in self.load:
            inside = region_nodes(spec.region, points, material, f"load[{len(loads)}]")
            field = np.zeros((lattice.dim,) + lattice.shape)
            for c in range(lattice.dim):
                field[c][inside] = spec.force[c]
            loads.append(BodyForce(jnp.asarray(field, dtype), spec.build_time_function()))
        loads += build_tractions(self.traction, points, material, self.grid.spacing, dtype)
        motions = build_motions(self.motion, points, material, dtype)
        no_fail = build_no_fail(self.no_fail, points, material)
        # The energy sums stay in the step whether or not energies are saved: measured,
        # the step without them is slower (XLA fuses the smaller program worse: float32
        # 3.25 vs 2.88 ms, float64 8.1 vs 5.8 ms on the paper grid), and the energy check
        # (the one guard against an unstable dt whose growth saturates) needs them. A
        # uniform initial velocity becomes the frame the state moves with (Simulation).
        velocity = self.initial.velocity
        sim = Simulation(
            model,
            lattice,
            tuple(loads),
            jnp.asarray(dt, dtype),
            frame_velocity=None if velocity is None else jnp.asarray(velocity, dtype),
            motions=motions,
            no_fail=no_fail,
            impactors=impactors,
        )
        # Every real parameter in the scene's precision: the laws and time functions keep
        # their scalars weakly typed, which under 64-bit JAX made them float64 in a
        # float32 run (a vmapped sweep then rounded t / duration differently).
        sim = jax.tree.map(
            lambda x: x.astype(dtype) if jnp.issubdtype(x.dtype, jnp.floating) else x, sim
        )
        if not self.time.quasi_static:
            warn_inexact_times(self, dt, n_steps)
        u0, v0 = self._initial_fields(points, material)
        return Setup(
            simulation=sim,
            state=initial_state(sim, u0, v0),
            saveat=self._saveat(dt, n_steps),
            points=points,
            n_steps=n_steps,
            dt=dt,
            dt_limit=dt_limit,
            energy_tolerance=self.time.energy_tolerance,
            check_every=self.time.check_every,
            load_times=self.time.equilibrium_times() if self.time.quasi_static else None,
            scene=self,
        )
