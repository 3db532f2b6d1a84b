"""Random scene documents (keys, types and values around a valid scene) give a Scene or
a SceneError with one line, never another exception."""

import os
import tomllib
import warnings

import pytest
import tomli_w
from bad_inputs import scene_dict, set_key

import pdfrac_jax as pf
from pdfrac_jax.scene import builtin_scene_text

hypothesis = pytest.importorskip("hypothesis")
st = hypothesis.strategies

_VALID = tomllib.loads(builtin_scene_text("small"))
_PATHS = []


def _collect(node, prefix=""):
    if isinstance(node, dict):
        for k, v in node.items():
            _collect(v, f"{prefix}{k}.")
    elif isinstance(node, list):
        for i, v in enumerate(node):
            _collect(v, f"{prefix}{i}.")
    _PATHS.append(prefix.rstrip("."))


_collect(_VALID)
_KEYS = sorted({p for p in _PATHS if p}) + [
    "model.degradation",
    "model.influence",
    "model.potential",
    "model.break_ratio",
    "initial.velocity",
    "output.extra",
    "time.dt",
    "time.check_every",
    "nonsense",
    "grid.nonsense",
]
_scalars = (
    st.none()
    | st.booleans()
    | st.integers(-(10**20), 10**20)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8)
)
_values = st.recursive(
    _scalars,
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=8,
)


@hypothesis.settings(max_examples=300, deadline=None, derandomize=True, database=None)
@hypothesis.given(st.lists(st.tuples(st.sampled_from(_KEYS), _values), min_size=1, max_size=4))
def test_fuzzed_scene_documents_give_a_scene_or_a_scene_error(changes):
    data = scene_dict({})
    for key, value in changes:
        try:
            set_key(data, key, value)
        except (KeyError, IndexError, TypeError, AttributeError, ValueError):
            continue  # the path does not exist in this document: leave it
    try:
        text = tomli_w.dumps(_drop_none(data))
    except (TypeError, ValueError):
        return  # not expressible as TOML (a NaN key, ...): nothing a user could write
    try:
        scene = pf.Scene.from_toml(text)
    except pf.SceneError as exc:
        assert "\n" not in str(exc).strip()
        return
    assert isinstance(scene, pf.Scene)


def _drop_none(node):
    if isinstance(node, dict):
        return {k: _drop_none(v) for k, v in node.items() if v is not None}
    if isinstance(node, list):
        return [_drop_none(v) for v in node if v is not None]
    return node


def _get(node, dotted):
    for key in dotted.split("."):
        node = node[int(key)] if key.isdigit() else node[key]
    return node


_NUMERIC = sorted(
    p
    for p in set(_PATHS)
    if p and isinstance(_get(_VALID, p), int | float) and not isinstance(_get(_VALID, p), bool)
)


@hypothesis.settings(max_examples=60, deadline=None, derandomize=True, database=None)
@hypothesis.given(
    st.lists(
        st.tuples(
            st.sampled_from(_NUMERIC),
            st.sampled_from([0.0, -1.0, 1e-6, 1e-3, 0.5, 2.0, 1e3, 1e6]),
        ),
        min_size=1,
        max_size=3,
    )
)
def test_plausible_numbers_build_a_setup_or_give_a_scene_error(changes):
    """Values near the valid ones (scaled, zeroed, negated) through the whole build."""
    data = scene_dict({})
    for key, factor in changes:
        set_key(data, key, _get(data, key) * factor)
    # A cap on what a build may use: a 200 m plate at h = 2 mm (5e6 nodes) is a valid
    # scene the size check lets through on a 24 GiB machine, and building it took the
    # suite's memory; with the cap it is refused like any scene too large.
    saved = os.environ.get("PDFRAC_MEMORY_BYTES")
    os.environ["PDFRAC_MEMORY_BYTES"] = str(2**30)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # warnings (inexact times, wide stencils) are fine
            setup = pf.Scene.from_dict(data).build()
    except pf.SceneError as exc:
        assert "\n" not in str(exc).strip()
        return
    finally:
        os.environ.pop("PDFRAC_MEMORY_BYTES")
        if saved is not None:
            os.environ["PDFRAC_MEMORY_BYTES"] = saved
    assert isinstance(setup, pf.Setup) and setup.n_steps >= 1
