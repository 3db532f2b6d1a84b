"""Scenes: the typed TOML schema of a run, the built-in scenes, and the build into a Setup.

`Scene` is the whole description; its sections are the `*Spec` classes here. Every key
and type is checked when a scene is made, in Python or from TOML.
"""

from ._builtin import BUILTIN_SCENES as BUILTIN_SCENES
from ._builtin import DEFAULT_SCENE as DEFAULT_SCENE
from ._builtin import builtin_scene_text as builtin_scene_text
from ._builtin import load_scene as load_scene
from ._condition_specs import ContactSpec as ContactSpec
from ._condition_specs import ImpactorSpec as ImpactorSpec
from ._condition_specs import MotionSpec as MotionSpec
from ._condition_specs import NoFailSpec as NoFailSpec
from ._condition_specs import TractionSpec as TractionSpec
from ._keys import SceneKey as SceneKey
from ._keys import SceneSection as SceneSection
from ._keys import scene_sections as scene_sections
from ._presets import PRESETS as PRESETS
from ._presets import apply_preset as apply_preset
from ._registry import DEGRADATIONS as DEGRADATIONS
from ._registry import INFLUENCES as INFLUENCES
from ._registry import POTENTIALS as POTENTIALS
from ._registry import SHAPES as SHAPES
from ._registry import TIME_FUNCTIONS as TIME_FUNCTIONS
from ._scene import Scene as Scene
from ._schedule import OutputSpec as OutputSpec
from ._schedule import ScheduleSpec as ScheduleSpec
from ._schema import Spec as Spec
from ._size import estimate_size as estimate_size
from ._specs import BodySpec as BodySpec
from ._specs import GridSpec as GridSpec
from ._specs import InitialSpec as InitialSpec
from ._specs import LoadSpec as LoadSpec
from ._specs import MaterialSpec as MaterialSpec
from ._specs import ModelSpec as ModelSpec
from ._specs import PartSpec as PartSpec
from ._specs import PrecrackSpec as PrecrackSpec
from ._specs import ShapeSpec as ShapeSpec
from ._time import TimeSpec as TimeSpec
