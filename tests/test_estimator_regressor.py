"""The regressor identity Y(q, dq, dq, ddq) theta = inverse dynamics, and the labels."""

from __future__ import annotations

import numpy as np
import pytest

from estimator.regressor import ModelStructure
from plant.model import AxisParams, PlantParams, inverse_dynamics, mass_matrix, two_link_arm


def _random_cartesian(
    rng: np.random.Generator, directional: bool
) -> tuple[PlantParams, dict[str, float]]:
    axes, theta = [], {}
    w = rng.uniform(10.0, 80.0, 2)
    for i, name in enumerate(("x", "y")):
        values = {"mass": rng.uniform(1, 20), "rotor_inertia": rng.uniform(0.1, 1)}
        values["spatial_frequency"] = w[i]
        for key in ("coulomb", "sqrt", "viscous", "periodic_sin", "periodic_cos"):
            lo = -3.0 if key.startswith("periodic") else 0.0
            pos, neg = rng.uniform(lo, 10.0, 2) if directional else (rng.uniform(lo, 10.0),) * 2
            values[key + "_pos"], values[key + "_neg"] = pos, neg
            if directional:
                theta[f"{key}_pos_{name}"], theta[f"{key}_neg_{name}"] = pos, neg
            else:
                theta[f"{key}_{name}"] = pos
        axes.append(AxisParams(**values))
    p = PlantParams(mechanism="xy_table", axis_names=("x", "y"), axes=tuple(axes))
    x, y = p.axes
    theta["inertia_x"] = x.mass + y.mass + x.rotor_inertia
    theta["inertia_y"] = y.mass + y.rotor_inertia
    return p, theta


@pytest.mark.parametrize("directional", [False, True])
def test_regressor_identity_cartesian(directional: bool) -> None:
    rng = np.random.default_rng(42)
    for _ in range(20):  # random parameters
        p, values = _random_cartesian(rng, directional)
        s = ModelStructure(
            axis_names=("x", "y"),
            spatial_frequency=tuple(a.spatial_frequency for a in p.axes),
            direction_dependent=directional,
        )
        theta = s.theta_from_dict(values)
        q = rng.uniform(0, 1, (50, 2))
        # |dq| >= 20 v_eps: the smooth sign equals sgn to double precision there
        dq = rng.choice([-1, 1], (50, 2)) * rng.uniform(20 * s.v_eps, 1.0, (50, 2))
        ddq = rng.normal(0, 3, (50, 2))
        y = s.regressor(q, dq, dq, ddq)
        np.testing.assert_allclose(
            y @ theta, inverse_dynamics(p, q, dq, ddq), rtol=1e-12, atol=1e-10
        )


def test_regressor_identity_two_link_arm_and_slotine_li_form() -> None:
    rng = np.random.default_rng(3)
    base = two_link_arm()
    s = ModelStructure(
        mechanism="two_link_arm", axis_names=("j1", "j2"), spatial_frequency=(4.0, 4.0)
    )
    for _ in range(20):
        a1, a2 = (
            AxisParams.symmetric(
                mass=rng.uniform(1, 5),
                rotor_inertia=rng.uniform(0.01, 0.1),
                length=rng.uniform(0.2, 0.5),
                com=0.1,
                link_inertia=rng.uniform(0.01, 0.1),
                coulomb=rng.uniform(0, 2),
                sqrt=rng.uniform(0, 1),
                viscous=rng.uniform(0, 3),
                periodic_sin=rng.uniform(-0.2, 0.2),
                periodic_cos=rng.uniform(-0.2, 0.2),
                spatial_frequency=4.0,
            )
            for _ in range(2)
        )  # fmt: skip
        p = PlantParams(
            mechanism="two_link_arm", axis_names=("j1", "j2"), axes=(a1, a2), gravity=base.gravity
        )
        g = p.gravity
        values = {
            "link_inertia_1": a1.link_inertia
            + a1.mass * a1.com**2
            + a2.mass * a1.length**2
            + a1.rotor_inertia,
            "link_inertia_2": a2.link_inertia + a2.mass * a2.com**2,
            "link_coupling": a2.mass * a1.length * a2.com,
            "link_gravity_1": (a1.mass * a1.com + a2.mass * a1.length) * g,
            "link_gravity_2": a2.mass * a2.com * g,
            "rotor_inertia_2": a2.rotor_inertia,
        }
        for name, a in (("j1", a1), ("j2", a2)):
            for key in ("coulomb", "sqrt", "viscous", "periodic_sin", "periodic_cos"):
                values[f"{key}_{name}"] = getattr(a, key + "_pos")
        theta = s.theta_from_dict(values)
        q = rng.uniform(-np.pi, np.pi, (40, 2))
        dq = rng.choice([-1, 1], (40, 2)) * rng.uniform(0.05, 2.0, (40, 2))
        ddq = rng.normal(0, 3, (40, 2))
        np.testing.assert_allclose(
            s.regressor(q, dq, dq, ddq) @ theta,
            inverse_dynamics(p, q, dq, ddq),
            rtol=1e-11,
            atol=1e-10,
        )
        # Slotine-Li form: Y(q, dq, dq_r, ddq_r) theta = M ddq_r + C(q, dq) dq_r + g(q, dq)
        dq_r, ddq_r = rng.normal(0, 1, (40, 2)), rng.normal(0, 3, (40, 2))
        h = -values["link_coupling"] * np.sin(q[:, 1])
        c = np.stack(
            [
                np.stack([h * dq[:, 1], h * (dq[:, 0] + dq[:, 1])], -1),
                np.stack([-h * dq[:, 0], 0 * h], -1),
            ],
            -2,
        )
        rest = inverse_dynamics(p, q, dq, np.zeros_like(q)) - np.einsum(
            "nij,nj->ni", c, dq
        )  # g(q, dq)
        expected = (
            np.einsum("nij,nj->ni", mass_matrix(p, q), ddq_r)
            + np.einsum("nij,nj->ni", c, dq_r)
            + rest
        )
        np.testing.assert_allclose(
            s.regressor(q, dq, dq_r, ddq_r) @ theta, expected, rtol=1e-11, atol=1e-10
        )


def test_labels_and_lookup() -> None:
    s = ModelStructure(direction_dependent=True)
    assert s.param_labels[:4] == ("inertia_x", "coulomb_pos_x", "coulomb_neg_x", "sqrt_pos_x")
    assert s.n_params == 2 * 11
    assert s.index("viscous_neg", "y") == s.param_labels.index("viscous_neg_y")
    with pytest.raises(ValueError, match="parameter 'coulomb_z' is not in the model"):
        s.index("coulomb", "z")
    with pytest.raises(ValueError, match=r"unknown parameter label\(s\) \['inertia_z'\]"):
        s.theta_from_dict({"inertia_z": 1.0})


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"mechanism": "scara"}, "mechanism must be one of"),
        ({"axis_names": ("x", "x")}, "axis_names must be unique"),
        ({"spatial_frequency": (50.0,)}, "one value per axis"),
        ({"spatial_frequency": (50.0, 0.0)}, r"spatial_frequency must be > 0"),
        ({"v_eps": 0.0}, "v_eps must be > 0"),
    ],
)
def test_bad_structures(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ModelStructure(**kwargs)


def test_regressor_checks_shapes() -> None:
    with pytest.raises(ValueError, match=r"q must have shape \(\.\.\., 2\)"):
        ModelStructure().regressor(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
