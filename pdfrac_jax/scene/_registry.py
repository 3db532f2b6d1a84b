"""From a TOML name to a component: one table per family, and nothing else reads the names.

Each entry is the component class and how its constructor's arguments come from the
scene's spec: {argument: spec key}. Adding a component is one line here beside its own
file (and a spec field if it brings a parameter the scene does not have yet).
"""

from typing import NamedTuple

from .._degradation import (
    InstantBreak,
    MaxStrainDegradation,
    NoDegradation,
    TimeIntegratedDegradation,
)
from .._errors import SceneError
from .._geometry import Circle, Cylinder, DiscCrack, PolygonCrack, Rectangle, Segment
from .._influence import ConstantInfluence, LinearInfluence, PolynomialInfluence, PowerInfluence
from .._loads import ConstantInTime, Pulse, Ramp
from .._potential import ConvexConcavePotential, ExponentialPotential
from ._schema import check_choice


class Entry(NamedTuple):
    component: type
    arguments: dict[str, str]  # constructor argument -> spec key
    required: tuple[str, ...] = ()  # spec keys without a default that this one needs

    def build(self, spec, **given):
        """The component, with `given` arguments and the rest read from `spec`."""
        kwargs = {arg: getattr(spec, key) for arg, key in self.arguments.items()}
        return self.component(**given, **kwargs)


def entry(table: dict, family: str, name: str, spec, path: str) -> Entry:
    """The table's entry for `name`, its required keys present in `spec`; else SceneError
    with a suggestion."""
    check_choice(f"{path}{family}", name, tuple(table))
    found = table[name]
    missing = [key for key in found.required if getattr(spec, key) is None]
    if missing:
        keys = " and ".join(missing)
        raise SceneError(f"{path}{family} = {name!r} needs {keys} in the same table.")
    return found


POTENTIALS = {
    # from_stiffness(C_plus, curvature, ...): the scene gives C^+ and g''(0).
    "exponential": Entry(ExponentialPotential.from_stiffness, {}),
    "convex_concave": Entry(
        ConvexConcavePotential.from_stiffness, {"compression_ratio": "compression_ratio"}
    ),
}

INFLUENCES = {
    "linear": Entry(LinearInfluence, {}),
    "constant": Entry(ConstantInfluence, {}),
    "polynomial": Entry(PolynomialInfluence, {"exponent": "influence_exponent"}),
    "power": Entry(
        lambda exponents: PowerInfluence(*exponents), {"exponents": "influence_exponents"}
    ),
}

DEGRADATIONS = {
    "instant_break": Entry(InstantBreak, {"break_ratio": "break_ratio"}),
    "max_strain": Entry(
        MaxStrainDegradation, {"onset_ratio": "onset_ratio", "broken_ratio": "break_ratio"}
    ),
    "time_integrated": Entry(
        TimeIntegratedDegradation,
        {"failure_integral": "failure_integral", "onset_ratio": "onset_ratio"},
        ("failure_integral",),
    ),
    "elastic": Entry(NoDegradation, {}),
}

TIME_FUNCTIONS = {
    "constant": Entry(ConstantInTime, {}),
    "ramp": Entry(Ramp, {"duration": "duration"}, ("duration",)),
    "pulse": Entry(
        lambda start, stop: Pulse(start, float("inf") if stop is None else stop),
        {"start": "start", "stop": "stop"},
    ),
}
TIME_FUNCTIONS["step"] = TIME_FUNCTIONS["pulse"]  # the name before 0.2

SHAPES = {
    "rectangle": Entry(Rectangle, {"lower": "lower", "upper": "upper"}, ("lower", "upper")),
    "circle": Entry(Circle, {"center": "center", "radius": "radius"}, ("center", "radius")),
    "cylinder": Entry(
        Cylinder,
        {"center": "center", "axis": "axis", "radius": "radius", "length": "length"},
        ("center", "axis", "radius", "length"),
    ),
}
SHAPES["box"] = SHAPES["rectangle"]  # the 3D names of the same shapes
SHAPES["sphere"] = SHAPES["circle"]

PRECRACKS = {
    "segment": Entry(Segment, {"start": "start", "end": "end"}),
    "rectangle": Entry(PolygonCrack.rectangle, {"lower": "lower", "upper": "upper"}),
    "polygon": Entry(PolygonCrack, {"vertices": "vertices"}),
    "disc": Entry(DiscCrack, {"center": "center", "normal": "normal", "radius": "radius"}),
}
# The keys that name each kind of pre-crack (a scene gives exactly one kind's).
PRECRACK_KEYS = {kind: tuple(e.arguments.values()) for kind, e in PRECRACKS.items()}
