"""Inverse job files: `pdfrac calibrate JOB.toml` with an [inverse] table (a scene, a
record or how to make a synthetic one, the start factors), and its report."""

import os
import tomllib
from typing import Any

import numpy as np

from ..scene import Spec
from ..scene._schema import check_choice
from ..scene._specs import require
from ._inverse import OBSERVABLES, PARAMETERS, run_inverse, write_record


class SyntheticSpec(Spec):
    """Make the record from the job's scene first (its own parameters are the truth)."""

    section = "inverse.synthetic"
    observables: tuple[str, ...]
    every: int
    n_steps: int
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
    synthetic: SyntheticSpec | None = None

    def validate(self):
        for name, value in self.start.items():
            check_choice("inverse.start", name, PARAMETERS)
            require(
                isinstance(value, int | float) and not isinstance(value, bool) and value > 0,
                f"inverse.start.{name} = {value!r} must be a positive factor.",
            )
        require(self.steps >= 1, f"inverse.steps = {self.steps!r} must be >= 1.")


class InverseJob(Spec):
    section = "scene"
    what = "the inverse job"
    inverse: InverseSpec
    title: str = ""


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
    setup = load_scene(scene_ref).build()
    lines = [
        f"inverse job: {job.title or path}",
        f"scene: {spec.scene}; start factors {dict(spec.start)}",
    ]
    syn = spec.synthetic
    runs = []
    for seed in syn.seeds if syn else (None,):
        record = local(spec.record)
        if syn:
            if len(syn.seeds) > 1:
                record = record.replace(".h5", f"_seed{seed}.h5")
            write_record(
                record,
                setup,
                syn.observables,
                every=syn.every,
                n_steps=syn.n_steps,
                probe_points=syn.probe_points,
                noise=syn.noise,
                seed=seed,
            )
            out(f"record {record} (synthetic, noise {syn.noise:g}, seed {seed})")
        result = run_inverse(
            setup,
            record,
            dict(spec.start),
            steps=spec.steps,
            learning_rate=spec.learning_rate,
            gauss_newton_steps=spec.gauss_newton_steps,
            out=out,
        )
        runs.append(result)
        errors = ", ".join(
            f"{k} {v:.5f} ({100 * (v - 1):+.3f}%)" for k, v in result["factors"].items()
        )
        lines.append(
            f"record {os.path.basename(record)}: {result['iterations']} iterations in "
            f"{result['wall_s']:.1f} s; loss {result['loss'][0]:.3e} -> {result['loss'][-1]:.3e}; "
            f"recovered factors (truth 1 for a synthetic record): {errors}"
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
