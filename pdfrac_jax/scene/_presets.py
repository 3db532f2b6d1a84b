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
        raise SceneError(f"preset {name!r} (grid.spacing x {factor}): {exc}") from None
