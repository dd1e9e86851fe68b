"""Physical parameters, mechanisms and the true friction/disturbance model."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from plant.model import (
    AXIS_FIELDS,
    AxisParams,
    PlantParams,
    friction_force,
    inverse_dynamics,
    kinetic_energy,
    mass_matrix,
    resolve_parameter,
    two_link_arm,
    xy_table,
    xy_table_realistic,
)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"mass": 0.0}, "mass must be > 0"),
        ({"coulomb_pos": -1.0}, "coulomb_pos must be >= 0"),
        ({"viscous_neg": float("nan")}, "viscous_neg must be finite"),
        ({"stribeck_velocity": 0.0}, "stribeck_velocity must be > 0"),
        ({"backlash": 1e-4}, "backlash.*finite stiffness"),
        ({"stiffness": 1e5, "rotor_inertia": 0.0}, "rotor_inertia must be > 0"),
    ],
)
def test_axis_params_refuses_unphysical_values(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        AxisParams(**kwargs)


def test_axis_params_refuses_wrong_type() -> None:
    with pytest.raises(TypeError, match="mass must be a real number"):
        AxisParams(mass="3")  # type: ignore[arg-type]


def test_plant_params_validation() -> None:
    with pytest.raises(ValueError, match="a xy_table has 2 axes"):
        PlantParams(mechanism="xy_table", axis_names=("x",), axes=(AxisParams(),))
    with pytest.raises(ValueError, match="unique"):
        PlantParams(axis_names=("x", "x"))
    with pytest.raises(ValueError, match="unknown axis 'z'"):
        xy_table().axis("z")
    with pytest.raises(ValueError, match="an arm link needs length > 0"):
        replace(two_link_arm(), axes=(AxisParams(), AxisParams()))


def test_symmetric_aliases_cover_both_directions() -> None:
    assert resolve_parameter("viscous") == ("viscous_pos", "viscous_neg")
    with pytest.raises(ValueError, match="unknown plant parameter 'colomb'"):
        resolve_parameter("colomb")
    p = xy_table().with_axis("x", coulomb=9.0, coulomb_neg=7.0)
    assert (p.axis("x").coulomb_pos, p.axis("x").coulomb_neg) == (9.0, 7.0)


def test_xy_table_mass_matrix_carries_the_y_slide() -> None:
    p = xy_table()
    m = mass_matrix(p, np.zeros(2))
    x, y = p.axes
    np.testing.assert_allclose(
        m, np.diag([x.mass + y.mass + x.rotor_inertia, y.mass + y.rotor_inertia]), rtol=0, atol=0
    )


def test_friction_force_hand_computed() -> None:
    # one axis with every term:
    # F = sgn(v) [Fc + Fs e^{-|v|/vs} + Fsat (1 - e^{-|v|/vsat}) + a sqrt|v| + b |v|]
    a = AxisParams.symmetric(
        coulomb=2.0,
        stribeck=1.0,
        stribeck_velocity=0.01,
        saturating=3.0,
        saturating_velocity=0.1,
        sqrt=4.0,
        viscous=5.0,
    )
    p = PlantParams(mechanism="independent", axis_names=("x",), axes=(a,))
    v = 0.05
    expected = 2.0 + math.exp(-5.0) + 3.0 * (1 - math.exp(-0.5)) + 4.0 * math.sqrt(v) + 5.0 * v
    got = friction_force(p, np.array([[v], [-v], [0.0]]))[:, 0]
    np.testing.assert_allclose(got, [expected, -expected, 0.0], rtol=1e-14, atol=0)


def test_direction_dependent_friction_uses_the_side_of_motion() -> None:
    p = xy_table().with_axis("y", coulomb_pos=3.0, coulomb_neg=6.0, sqrt=0.0, viscous=0.0)
    f = friction_force(p, np.array([[0.0, 0.2], [0.0, -0.2]]))[:, 1]
    np.testing.assert_allclose(f, [3.0, -6.0], rtol=1e-14, atol=0)


def test_arm_mass_matrix_symmetric_positive_definite_and_energy_positive() -> None:
    rng = np.random.default_rng(1)
    arm = two_link_arm()
    q = rng.uniform(-np.pi, np.pi, (200, 2))
    m = mass_matrix(arm, q)
    np.testing.assert_allclose(m, np.swapaxes(m, -1, -2), rtol=0, atol=1e-15)
    assert np.linalg.eigvalsh(m).min() > 0
    dq = rng.standard_normal((200, 2))
    assert np.all(kinetic_energy(arm, q, dq) > 0)


def test_arm_inverse_dynamics_matches_lagrange_by_finite_differences() -> None:
    """tau = d/dt(dL/d dq) - dL/dq, evaluated numerically from T and V, equals the model."""
    from plant.model import potential_energy

    arm = two_link_arm()
    axes = tuple(
        replace(
            a,
            **{
                n: 0.0
                for n in AXIS_FIELDS
                if n.startswith(("coulomb", "viscous", "periodic_s", "periodic_c"))
            },
        )
        for a in arm.axes
    )
    arm = replace(arm, axes=axes)
    q, dq, ddq = np.array([0.4, -0.7]), np.array([1.3, -0.6]), np.array([0.5, 2.0])
    h = 1e-4  # nested central differences: truncation and rounding both ~1e-8

    def lagrangian_grad(q_: np.ndarray, dq_: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        grad_q, grad_dq = np.empty(2), np.empty(2)
        for i in range(2):
            e = np.zeros(2)
            e[i] = h
            lag = lambda a, b: kinetic_energy(arm, a, b) - potential_energy(arm, a)  # noqa: E731
            grad_q[i] = (lag(q_ + e, dq_) - lag(q_ - e, dq_)) / (2 * h)
            grad_dq[i] = (lag(q_, dq_ + e) - lag(q_, dq_ - e)) / (2 * h)
        return grad_q, grad_dq

    # d/dt of dL/d dq along (q + dq t + ddq t^2 / 2)
    _, p_plus = lagrangian_grad(q + h * dq + 0.5 * h * h * ddq, dq + h * ddq)
    _, p_minus = lagrangian_grad(q - h * dq + 0.5 * h * h * ddq, dq - h * ddq)
    grad_q, _ = lagrangian_grad(q, dq)
    tau = (p_plus - p_minus) / (2 * h) - grad_q
    np.testing.assert_allclose(inverse_dynamics(arm, q, dq, ddq), tau, rtol=1e-6, atol=1e-6)


def test_realistic_preset_switches_on_the_unmodelled_effects() -> None:
    p = xy_table_realistic()
    for a in p.axes:
        assert a.compliant and a.encoder_resolution > 0 and a.stribeck_pos > 0 and a.sqrt_pos == 0
    assert not any(a.compliant for a in xy_table().axes)


def test_position_friction_and_coupling_in_inverse_dynamics() -> None:
    """Friction along the travel adds sgn(v) dF inside [start, end); coupling adds c dq_j."""
    from plant.model import inverse_dynamics, xy_table

    base = xy_table()
    p = xy_table(position_friction_y=1.5, position_friction_start_y=0.4,
                 position_friction_end_y=0.5, coupling_x=2.0, coupling_axis_x=1.0)
    dq, ddq = np.array([0.1, -0.2]), np.zeros(2)
    inside = inverse_dynamics(p, np.array([0.5, 0.45]), dq, ddq)
    outside = inverse_dynamics(p, np.array([0.5, 0.55]), dq, ddq)
    ref_in = inverse_dynamics(base, np.array([0.5, 0.45]), dq, ddq)
    ref_out = inverse_dynamics(base, np.array([0.5, 0.55]), dq, ddq)
    np.testing.assert_allclose(inside - ref_in, [2.0 * -0.2, -1.5], rtol=0, atol=1e-12)
    np.testing.assert_allclose(outside - ref_out, [2.0 * -0.2, 0.0], rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="coupling_axis"):
        xy_table(coupling_axis_x=2.0)
