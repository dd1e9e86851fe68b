"""Tests of estimator.terms: the catalog of extra regressor columns."""

from __future__ import annotations

import numpy as np
import pytest

from estimator.terms import CATALOG, OFFSET, Term, revolute_unit, term


def _velocity(q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    return dq


def test_offset_is_a_constant_column_on_each_axis() -> None:
    q = np.zeros((4, 2))
    y = OFFSET.columns(q, q, q, ("x", "y"))
    assert y.shape == (4, 2, 2)
    np.testing.assert_array_equal(y[0], np.eye(2))
    assert OFFSET.labels(("x", "y")) == ("offset_x", "offset_y")


def test_term_restricted_to_axes_keeps_model_axis_order() -> None:
    t = OFFSET.on("z", "x")
    assert t.labels(("x", "y", "z")) == ("offset_x", "offset_z")
    y = t.columns(np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)), ("x", "y", "z"))
    np.testing.assert_array_equal(y[0], [[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])


def test_shared_term_has_one_label_and_a_column_on_every_axis() -> None:
    coupling = Term(
        name="coupling", unit="N s/m", description="test", column=_velocity, shared=True
    )
    dq = np.array([[0.1, -0.2]])
    y = coupling.columns(np.zeros_like(dq), dq, np.zeros_like(dq), ("x", "y"))
    assert coupling.labels(("x", "y")) == ("coupling",)
    np.testing.assert_array_equal(y[0, :, 0], [0.1, -0.2])


def test_units_follow_the_axis_kind() -> None:
    assert OFFSET.units(("x", "j"), ("m", "rad")) == ("N", "N m")
    assert revolute_unit("N s/m") == "N m s/rad"
    assert revolute_unit("kg") == "kg m^2"
    assert revolute_unit("N (s/m)^0.5") == "N m (s/rad)^0.5"


def test_catalog_lookup() -> None:
    assert term("offset") is OFFSET
    assert set(CATALOG) == {"offset"}
    with pytest.raises(ValueError, match="unknown term 'stribeck'.*offset"):
        term("stribeck")
    with pytest.raises(TypeError):
        CATALOG["x"] = OFFSET  # type: ignore[index]  # read-only mapping


def test_column_function_output_shape_is_checked() -> None:
    bad = Term(
        name="bad", unit="N", description="wrong shape", column=lambda q, dq, ddq: q[..., :1]
    )
    with pytest.raises(ValueError, match="term 'bad' must return shape"):
        bad.columns(np.zeros((3, 2)), np.zeros((3, 2)), np.zeros((3, 2)), ("x", "y"))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"name": "Offset"}, "name must be lower case"),
        ({"name": ""}, "name must be lower case"),
        ({"axes": ()}, "axes of term 'offset' must be non-empty"),
        ({"axes": ("x", "x")}, "must be unique"),
        ({"axes": ("x",), "shared": True}, "a shared term"),
    ],
)
def test_bad_term_is_refused(kwargs: dict, match: str) -> None:
    base = {"name": "offset", "unit": "N", "description": "d", "column": _velocity}
    with pytest.raises(ValueError, match=match):
        Term(**{**base, **kwargs})


def test_term_on_unknown_axis_names_the_axis() -> None:
    with pytest.raises(ValueError, match=r"axes \['z'\] that the model lacks"):
        OFFSET.on("z").labels(("x", "y"))


def test_column_must_be_callable() -> None:
    with pytest.raises(TypeError, match="column of term 'offset' must be callable"):
        Term(name="offset", unit="N", description="d", column=1.0)  # type: ignore[arg-type]
