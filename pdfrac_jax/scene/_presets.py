"""Named speed/accuracy presets: a scene's grid spacing (and its time step, if given)
scaled by a factor, the stencil ratio m = eps/h kept. The factors and what each preset
costs and errs were measured by `pdfrac study accuracy` (README, "What accuracy costs")."""

# preset -> spacing factor (the horizon and a given dt scale with it)
PRESETS = {"fast": 2.0, "default": 1.0, "accurate": 0.5}


def apply_preset(scene, name: str):
    """The scene with preset `name` applied (its `preset` key cleared): grid.spacing,
    grid.horizon and time.dt (when given) times the preset's factor; the body, loads
    and saves unchanged."""
    from .._errors import SceneError
    from ._schema import check_choice

    if not name:
        return scene
    check_choice("preset", name, tuple(PRESETS))
    factor = PRESETS[name]
    data = scene.to_dict()
    data.pop("preset", None)
    grid = data["grid"]
    data["grid"] = {
        **grid,
        "spacing": grid["spacing"] * factor,
        "horizon": grid["horizon"] * factor,
    }
    if data["time"].get("dt") is not None:
        data["time"] = {**data["time"], "dt": data["time"]["dt"] * factor}
    try:
        return type(scene).from_dict(data)
    except SceneError as exc:
        raise preset_refusal(name, exc) from None


def preset_refusal(name: str, exc: Exception):
    """A scene refusal under a preset, saying which preset (and its factor) led to it."""
    from .._errors import SceneError

    return SceneError(f"preset {name!r} (grid.spacing x {PRESETS[name]}): {exc}")


def load_totals(scene) -> list[float]:
    """Per [[load]], the magnitude of its total force sum_x |B| V over the nodes it covers
    (N/m per unit thickness in 2D, N in 3D) on the scene's own grid."""
    import numpy as np

    from .._lattice import _grid_points, grid_shape

    body = scene.body.build()
    h = scene.grid.spacing
    points = _grid_points(tuple(body.bounds()[0]), grid_shape(body, h), h)
    material = body.contains(points)
    dim = points.shape[-1]
    return [
        float(np.linalg.norm(load.force))
        * float(np.sum(load.region.build().contains(points) & material))
        * h**dim
        for load in scene.load
    ]


def preset_load_changes(scene, preset_scene, name: str) -> list[str]:
    """What a preset does to each body-force load's total (a band the new spacing
    resolves with another number of rows holds another force): one line per load
    whose total moves by more than 1%."""
    from .._fields import force_units

    lines = []
    units = force_units(scene.body.build().dimension)
    before, after = load_totals(scene), load_totals(preset_scene)
    for i, (a, b) in enumerate(zip(before, after, strict=True)):
        if abs(b - a) > 0.01 * a:
            ratio = f"x {b / a:.3g}" if a > 0 else "none before"
            lines.append(
                f"preset {name!r} changes load[{i}]'s total from {a:.4g} to {b:.4g} {units} "
                f"({ratio}: its region holds a different number of node rows at "
                f"grid.spacing = {preset_scene.grid.spacing:.4g} m); a [[traction]] on the "
                "edge keeps its total at every spacing"
            )
    return lines
