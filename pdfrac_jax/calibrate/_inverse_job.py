"""Inverse job files: `pdfrac calibrate JOB.toml` with an [inverse] table (a scene, a
record or how to make a synthetic one, the start factors), and its report."""

import os
import tomllib
from typing import Any

import numpy as np

from ..scene import Spec
from ..scene._schema import check_choice
from ..scene._specs import require
from ._inverse import PARAMETERS, run_inverse
from ._record import OBSERVABLES, write_record


class SyntheticSpec(Spec):
    """Make the record from the job's scene first (its own parameters are the truth), or
    from that scene with `overrides` (dotted keys: a record the fitting model did not
    make, e.g. preset = "accurate" or "model.degradation" = "instant_break"). `every`
    and `n_steps` count the fitting scene's steps."""

    section = "inverse.synthetic"
    observables: tuple[str, ...]
    every: int
    n_steps: int
    overrides: Any = None  # {dotted scene key: value} for the record's scene
    probe_points: tuple[tuple[float, ...], ...] = ()
    noise: float = 0.0
    seeds: tuple[int, ...] = (0,)

    def validate(self):
        for name in self.observables:
            check_choice("inverse.synthetic.observables[]", name, OBSERVABLES)
        require(
            self.every >= 1 and self.n_steps >= self.every,
            "inverse.synthetic: need 1 <= every <= n_steps.",
        )
        require(
            0 <= self.noise < 1, f"inverse.synthetic.noise = {self.noise!r} must lie in [0, 1)."
        )
        require(bool(self.seeds), "inverse.synthetic.seeds: give at least one seed.")


class InverseSpec(Spec):
    """What to fit (start factors on the scene's values) to which record."""

    section = "inverse"
    scene: str
    record: str
    start: Any  # {parameter: start factor}
    steps: int = 30
    learning_rate: float | None = None  # None: L-BFGS; a number: Adam with it
    gauss_newton_steps: int = 4  # Levenberg-Marquardt steps after the gradient fit
    starts: Any = ()  # more start tables: a multi-start, `start_steps` iterations each
    start_steps: int = 10
    overrides: Any = None  # {dotted scene key: value} for the fitting scene
    windows: Any = ()  # continuation in time: Levenberg-Marquardt on the first N steps
    window_steps: int = 4  # Levenberg-Marquardt steps on each window
    synthetic: SyntheticSpec | None = None

    def validate(self):
        require(
            isinstance(self.starts, list | tuple) and all(isinstance(t, dict) for t in self.starts),
            f"inverse.starts = {self.starts!r} must be a list of tables like inverse.start.",
        )
        for key, table in [("inverse.start", self.start)] + [
            (f"inverse.starts[{i}]", t) for i, t in enumerate(self.starts)
        ]:
            for name, value in table.items():
                check_choice(key, name, PARAMETERS)
                require(
                    isinstance(value, int | float) and not isinstance(value, bool) and value > 0,
                    f"{key}.{name} = {value!r} must be a positive factor.",
                )
            require(
                sorted(table) == sorted(self.start),
                f"{key} names {sorted(table)}; every start names {sorted(self.start)}.",
            )
        require(
            self.steps >= 1 or (self.steps == 0 and self.gauss_newton_steps >= 1),
            f"inverse.steps = {self.steps!r} must be >= 1 (or 0 with gauss_newton_steps >= 1: "
            "a Levenberg-Marquardt fit alone).",
        )
        require(
            not self.starts or 1 <= self.start_steps <= self.steps,
            f"inverse.start_steps = {self.start_steps!r} must lie in [1, steps = {self.steps}].",
        )
        require(
            isinstance(self.windows, list | tuple)
            and all(isinstance(n, int) and not isinstance(n, bool) and n > 0 for n in self.windows)
            and list(self.windows) == sorted(set(self.windows)),
            f"inverse.windows = {self.windows!r} must be increasing step counts, e.g. [600, 1200].",
        )
        require(
            self.window_steps >= 1,
            f"inverse.window_steps = {self.window_steps!r} must be >= 1.",
        )
        syn = self.synthetic
        for n in self.windows if syn else ():
            require(
                n % syn.every == 0 and n < syn.n_steps,
                f"inverse.windows: {n} steps must be a multiple of inverse.synthetic.every = "
                f"{syn.every} below n_steps = {syn.n_steps}.",
            )
        for key, table in (("inverse.overrides", self.overrides),) + (
            (("inverse.synthetic.overrides", self.synthetic.overrides),) if self.synthetic else ()
        ):
            require(
                table is None or isinstance(table, dict),
                f"{key} = {table!r} must be a table of dotted scene keys, e.g. "
                '{ "model.degradation" = "instant_break" }.',
            )


class InverseJob(Spec):
    section = "scene"
    what = "the inverse job"
    inverse: InverseSpec
    title: str = ""


def with_overrides(scene, overrides, option: str):
    """The scene with the dotted keys of `overrides` set (checked as a scene is)."""
    from .._sweep._vary import set_keys

    return type(scene).from_dict(set_keys(scene.to_dict(), overrides or {}, option))


def run_inverse_job(path: str, out=print) -> str:
    """Run an inverse job file; returns its report (also written next to it)."""
    from ..scene import load_scene

    with open(path, "rb") as f:
        job = InverseJob.from_dict(tomllib.load(f))
    spec = job.inverse
    here = os.path.dirname(os.path.abspath(path))

    def local(name):
        return name if os.path.isabs(name) else os.path.join(here, name)

    scene_ref = spec.scene if not spec.scene.endswith(".toml") else local(spec.scene)
    scene = with_overrides(load_scene(scene_ref), spec.overrides, "inverse.overrides")
    setup = scene.build()
    lines = [
        f"inverse job: {job.title or path}",
        f"scene: {spec.scene}"
        + (f" with {dict(spec.overrides)}" if spec.overrides else "")
        + f"; start factors {dict(spec.start)}"
        + (
            f" and {len(spec.starts)} more starts ({spec.start_steps} iterations each)"
            if spec.starts
            else ""
        ),
    ]
    syn = spec.synthetic
    runs = []
    for seed in syn.seeds if syn else (None,):
        record = local(spec.record)
        if syn:
            if len(syn.seeds) > 1:
                record = record.replace(".h5", f"_seed{seed}.h5")
            lines.extend(_write_synthetic(record, scene, setup, syn, seed, out))
        result = run_inverse(
            setup,
            record,
            dict(spec.start),
            steps=spec.steps,
            learning_rate=spec.learning_rate,
            gauss_newton_steps=spec.gauss_newton_steps,
            starts=[dict(t) for t in spec.starts],
            start_steps=spec.start_steps,
            windows=tuple(spec.windows),
            window_steps=spec.window_steps,
            out=out,
        )
        runs.append(result)
        errors = ", ".join(
            f"{k} {v:.5f} ({100 * (v - 1):+.3f}%)" for k, v in result["factors"].items()
        )
        truth = "truth 1 for a record made by the fitting scene"
        lines.append(
            f"record {os.path.basename(record)}: {result['iterations']} L-BFGS iterations and "
            f"{spec.gauss_newton_steps} Levenberg-Marquardt steps"
            + (f" after windows of {list(spec.windows)} steps" if spec.windows else "")
            + f" in {result['wall_s']:.1f} s; loss {result['loss'][0]:.3e} -> "
            f"{result['loss'][-1]:.3e}; recovered factors ({truth}): {errors}"
        )
        for part in result.get("windows", []):
            lines.append(
                f"  first on the record's first {part['n_steps']} steps ({spec.window_steps} "
                f"Levenberg-Marquardt steps): loss {part['loss'][0]:.3e} -> "
                f"{part['loss'][-1]:.3e}; factors "
                + ", ".join(
                    f"{k} {float(v):.5f}"
                    for k, v in zip(sorted(spec.start), part["factors"], strict=True)
                )
            )
        if spec.starts:
            lines.append(
                f"  loss after {spec.start_steps} iterations from each start: "
                + ", ".join(f"{v:.3e}" for v in result["start_losses"])
            )
        lines.extend(gauss_newton_lines(result["gauss_newton"]))
    if len(runs) > 1:
        for name in spec.start:
            values = np.asarray([r["factors"][name] for r in runs])
            predicted = [
                r["gauss_newton"]["std"][r["gauss_newton"]["names"].index(name)] for r in runs
            ]
            lines.append(
                f"{name}: mean {values.mean():.5f}, spread (std) {values.std(ddof=1):.5f} "
                f"over {len(runs)} noise seeds; Gauss-Newton std {np.mean(predicted):.5f} "
                "(mean over the seeds)"
            )
    lines.append(
        "loss along the way (first run, every 5 iterations): "
        + ", ".join(f"{v:.2e}" for v in runs[0]["loss"][::5])
    )
    report = "\n".join(lines)
    with open(os.path.splitext(path)[0] + "_report.txt", "w") as f:
        f.write(report + "\n")
    return report


def _write_synthetic(record, scene, setup, syn, seed, out) -> list[str]:
    """Write a synthetic record (from the fitting scene, or from it with the synthetic
    overrides) at the fitting scene's observation times; the report's lines on it."""
    lines = []
    source = setup
    every, n_steps = syn.every, syn.n_steps
    if syn.overrides:
        source = with_overrides(scene, syn.overrides, "inverse.synthetic.overrides").build()
        ratio = float(setup.simulation.dt) / float(source.simulation.dt)
        require(
            abs(ratio - round(ratio)) < 1e-6 * ratio and round(ratio) >= 1,
            f"inverse.synthetic.overrides: the record's dt = {float(source.simulation.dt):.6g} s "
            f"must divide the fitting scene's dt = {float(setup.simulation.dt):.6g} s; set "
            "time.dt in both.",
        )
        every, n_steps = every * round(ratio), n_steps * round(ratio)
        shape = source.state.u.shape[1:]
        lines.append(
            f"record made with {dict(syn.overrides)}: grid {shape}, dt "
            f"{float(source.simulation.dt):.6g} s, {n_steps} steps (the fit: grid "
            f"{setup.state.u.shape[1:]}, dt {float(setup.simulation.dt):.6g} s, "
            f"{syn.n_steps} steps)"
        )
    write_record(
        record,
        source,
        syn.observables,
        every=every,
        n_steps=n_steps,
        probe_points=syn.probe_points,
        noise=syn.noise,
        seed=seed,
    )
    out(f"record {record} (synthetic, noise {syn.noise:g}, seed {seed})")
    return lines


def gauss_newton_lines(gn) -> list[str]:
    """The report's lines on the Gauss-Newton covariance at an optimum."""
    names = gn["names"]
    std = ", ".join(
        f"{k} {f:.5f} +- {f * e:.5f}"
        for k, f, e in zip(names, gn["factors"], gn["std"], strict=True)
    )
    pairs = [
        f"{names[i]}/{names[j]} {gn['correlation'][i, j]:+.3f}"
        for i in range(len(names))
        for j in range(i + 1, len(names))
    ]
    weakest = ", ".join(
        f"{k} {c:+.3f}" for k, c in zip(names, gn["eigenvectors"][:, 0], strict=True)
    )
    return [
        f"  Gauss-Newton at the optimum (J^T J of the weighted residuals, J by jax.jacfwd): "
        f"misfit variance {gn['sigma2']:.3e}; factors {std} (one std)",
        f"  correlations {', '.join(pairs)}; condition number of J^T J {gn['condition']:.3e}; "
        f"least-determined direction in log-factors ({weakest})",
    ]
