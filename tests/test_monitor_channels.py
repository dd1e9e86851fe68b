"""Which labels the monitor watches, and the periodic amplitude."""

from __future__ import annotations

import numpy as np
import pytest

from monitor.channels import channel_values, monitored_channels, split_label


def test_default_channels_per_axis(xy_labels):
    chans = monitored_channels(xy_labels + ["link_coupling"])
    assert [c.key for c in chans] == ["coulomb_x", "viscous_x", "periodic_x",
                                      "coulomb_y", "viscous_y", "periodic_y"]
    assert chans[2].sources == (4, 5) and chans[5].sources == (10, 11)


def test_direction_dependent_labels():
    labels = ["coulomb_pos_a3", "coulomb_neg_a3", "viscous_pos_a3", "viscous_neg_a3",
              "periodic_sin_pos_a3", "periodic_sin_neg_a3", "periodic_cos_pos_a3",
              "periodic_cos_neg_a3"]
    chans = monitored_channels(labels)
    assert [c.parameter for c in chans] == ["coulomb_pos", "coulomb_neg", "viscous_pos",
                                            "viscous_neg", "periodic_pos", "periodic_neg"]
    assert {c.axis for c in chans} == {"a3"}
    assert chans[4].sources == (4, 6) and chans[4].side == "pos" and chans[4].base == "periodic"


def test_optional_parameters_and_amplitude(xy_labels, xy_nominal):
    chans = monitored_channels(xy_labels, ["inertia", "sqrt", "periodic"])
    assert [c.key for c in chans][:3] == ["inertia_x", "sqrt_x", "periodic_x"]
    values = channel_values(chans, np.stack([xy_nominal, 2 * xy_nominal]))
    np.testing.assert_allclose(values[:, 2], [1.0, 2.0], rtol=1e-15)  # sqrt(0.6^2 + 0.8^2)


def test_axis_names_disambiguate():
    assert split_label("coulomb_pos_x") == ("coulomb_pos", "x")
    assert split_label("coulomb_pos_x", axes=["pos_x"]) == ("coulomb", "pos_x")
    assert split_label("link_inertia_1") is None


@pytest.mark.parametrize(
    ("labels", "parameters", "match"),
    [(["coulomb_x", "coulomb_x"], ("coulomb",), "unique"),
     (["coulomb_x"], ("friction",), "parameters")],
)
def test_bad_labels_or_parameters(labels, parameters, match):
    with pytest.raises(ValueError, match=match):
        monitored_channels(labels, parameters)
