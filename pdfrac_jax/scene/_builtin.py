"""The built-in scenes, one TOML file each in `builtin/`: read, listed, printed."""

import importlib.resources

from .._errors import SceneError
from ._scene import Scene
from ._schema import _did_you_mean

BUILTIN_SCENES = (
    "paper_branching",
    "paper_straight",
    "paper_held",
    "small",
    "cylinder_drop",
    "tension_static",
    "notched_block",
)
DEFAULT_SCENE = "paper_branching"


def builtin_scene_text(name: str) -> str:
    """The TOML text of a built-in scene, comments included (what `pdfrac scene NAME` prints)."""
    if name not in BUILTIN_SCENES:
        raise SceneError(f"no built-in scene {name!r}; the built-in scenes are {BUILTIN_SCENES}.")
    return importlib.resources.files(__package__).joinpath(f"builtin/{name}.toml").read_text()


def load_scene(name_or_path: str | None = None) -> Scene:
    """A built-in scene by name (default: the paper's branching plate) or a TOML file.

    Arguments:
        name_or_path: one of BUILTIN_SCENES, or the path of a .toml file.

    Returns:
        The validated Scene.

    Raises:
        SceneError: an unknown name, an unreadable file or an invalid scene.
    """
    name = name_or_path or DEFAULT_SCENE
    if name in BUILTIN_SCENES:
        return Scene.from_toml(builtin_scene_text(name))
    if not name.endswith(".toml"):
        raise SceneError(
            f"scene {name!r} is neither a built-in scene {BUILTIN_SCENES} nor a .toml file."
            + _did_you_mean(name, BUILTIN_SCENES)
        )
    return Scene.from_toml(name)
