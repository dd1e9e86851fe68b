"""Fault schedules: pure definition, vectorized schedule, TOML declaration."""

from __future__ import annotations

import numpy as np
import pytest

from plant.faults import (
    AbruptFault,
    FaultSchedule,
    GradualWear,
    IntermittentFault,
    apply_faults,
    fault_to_mapping,
    load_faults,
)
from plant.model import AXIS_FIELDS, xy_table


def test_abrupt_wear_and_intermittent_at_their_times() -> None:
    p = xy_table()
    faults = [
        AbruptFault(axis="y", parameter="coulomb", t_start=8.0, factor=2.0),
        GradualWear(axis="x", parameter="viscous", t_start=2.0, rate=0.5, t_end=6.0),
        IntermittentFault(
            axis="x", parameter="coulomb_pos", t_start=1.0, period=2.0, duty=0.25, delta=3.0
        ),
    ]
    at = lambda t: apply_faults(p, faults, t)  # noqa: E731
    assert at(7.999).axis("y").coulomb_pos == 4.0
    assert at(8.0).axis("y").coulomb_neg == 8.0
    assert at(2.0).axis("x").viscous_pos == 20.0
    assert at(4.0).axis("x").viscous_neg == pytest.approx(21.0)
    assert at(10.0).axis("x").viscous_pos == pytest.approx(22.0)  # stops at t_end
    assert at(1.2).axis("x").coulomb_pos == 11.0 and at(1.2).axis("x").coulomb_neg == 8.0
    assert at(1.6).axis("x").coulomb_pos == 8.0
    assert at(3.4).axis("x").coulomb_pos == 11.0


def test_apply_faults_is_pure() -> None:
    p = xy_table()
    apply_faults(p, [AbruptFault(axis="y", parameter="coulomb", t_start=0.0, factor=2.0)], 1.0)
    assert p.axis("y").coulomb_pos == 4.0


def test_several_faults_on_one_parameter_compose() -> None:
    p = xy_table()
    faults = [
        AbruptFault(axis="y", parameter="viscous", t_start=1.0, factor=2.0),
        AbruptFault(axis="y", parameter="viscous", t_start=2.0, factor=1.5, delta=1.0),
    ]
    # base * prod(factor) + sum(delta) = 12 * 2 * 1.5 + 1
    assert apply_faults(p, faults, 3.0).axis("y").viscous_pos == pytest.approx(37.0)


def test_vectorized_schedule_equals_the_pure_definition() -> None:
    p = xy_table()
    per_run = [
        [],
        [
            AbruptFault(axis="y", parameter="coulomb", t_start=1.0, factor=2.0),
            AbruptFault(axis="y", parameter="coulomb", t_start=1.5, delta=1.0),
        ],
        [GradualWear(axis="x", parameter="periodic_sin", t_start=0.5, rate=0.2)],
        [
            IntermittentFault(
                axis="x", parameter="viscous_neg", t_start=0.2, period=0.4, duty=0.5, factor=3.0
            )
        ],
    ]
    schedule = FaultSchedule(per_run, p.axis_names)
    base = np.repeat(p.to_array()[:, None, :], len(per_run), axis=1)
    for t in np.linspace(0.0, 3.0, 61):
        got = schedule.apply(base, float(t))
        for run, faults in enumerate(per_run):
            np.testing.assert_allclose(
                got[:, run, :], apply_faults(p, faults, float(t)).to_array(), rtol=1e-15, atol=0
            )


def test_schedule_refuses_a_fault_that_makes_friction_negative() -> None:
    schedule = FaultSchedule(
        [[GradualWear(axis="y", parameter="coulomb", t_start=1.0, rate=-1.0)]], ("x", "y")
    )
    base = xy_table().to_array()[:, None, :]
    schedule.validate(base, 4.0)  # 4 - 3 = 1 N at 4 s: fine
    with pytest.raises(
        ValueError, match="run 0: fault wear on axis 'y' drives coulomb_pos to -1 at t = 6 s"
    ):
        schedule.validate(base, 6.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"axis": "y", "parameter": "colomb", "t_start": 1.0}, "unknown plant parameter 'colomb'"),
        ({"axis": "y", "parameter": "coulomb", "t_start": -1.0}, "t_start must be finite and >= 0"),
        (
            {"axis": "y", "parameter": "coulomb", "t_start": 1.0, "factor": -2.0},
            "factor must be finite and >= 0",
        ),
    ],
)
def test_bad_faults_are_refused(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        AbruptFault(**kwargs)


def test_toml_round_trip_and_errors(tmp_path) -> None:
    path = tmp_path / "faults.toml"
    path.write_text(
        '[[fault]]\nkind = "abrupt"\naxis = "y"\nparameter = "coulomb"\n'
        "t_start = 8.0\nfactor = 2.0\n"
        '[[fault]]\nkind = "wear"\naxis = "x"\nparameter = "viscous"\nt_start = 0.0\nrate = 0.5\n'
    )
    faults = load_faults(path)
    assert faults == (
        AbruptFault(axis="y", parameter="coulomb", t_start=8.0, factor=2.0),
        GradualWear(axis="x", parameter="viscous", t_start=0.0, rate=0.5),
    )
    assert fault_to_mapping(faults[1]) == {
        "kind": "wear",
        "axis": "x",
        "parameter": "viscous",
        "t_start": 0.0,
        "rate": 0.5,
    }
    bad = tmp_path / "bad.toml"
    bad.write_text(
        '[[fault]]\nkind = "abrupt"\naxis = "y"\nparameter = "coulomb"\n'
        "t_start = 1.0\nfactr = 2.0\n"
    )
    with pytest.raises(ValueError, match=r"bad.toml: fault 1: .*factr"):
        load_faults(bad)
    bad.write_text('[[fault]]\nkind = "broken"\n')
    with pytest.raises(ValueError, match=r"bad.toml: fault 1: kind must be one of"):
        load_faults(bad)
    with pytest.raises(ValueError, match="no such fault file"):
        load_faults(tmp_path / "missing.toml")


def test_field_names_are_the_axis_fields() -> None:
    assert "coulomb_pos" in AXIS_FIELDS and "spatial_frequency" in AXIS_FIELDS
