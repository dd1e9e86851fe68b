"""The recording test set (api.testset): layout, faults and truth, generation, batching."""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import replace

import numpy as np
import pytest

from api.testset import (
    DURATIONS,
    HEALTHY_START,
    RecordingCase,
    RecordingFault,
    batches,
    generate_batch,
    generate_recording,
    quick_recording_set,
    recording_set,
    trajectory,
)


def test_the_set_is_seeded_balanced_and_its_parts_independent() -> None:
    cases = recording_set(0)
    assert cases == recording_set(0)
    assert cases != recording_set(1)
    # 3 controllers x 4 trajectories x 12 per group x 2 parts
    assert len(cases) == 288
    parts = Counter(c.part for c in cases)
    assert parts == {"tuning": 144, "held_out": 144}
    # the tuning part does not depend on whether the held-out part is drawn too
    tuning = [c for c in cases if c.part == "tuning"]
    alone = recording_set(0, parts=("tuning",))
    assert [replace(c, index=0) for c in alone] == [replace(c, index=0) for c in tuning]
    held = [c for c in cases if c.part == "held_out"]
    assert {c.plant_overrides for c in held}.isdisjoint({c.plant_overrides for c in tuning})
    # round(0.3 * 12) = 4 healthy per group: 96; the faults cycle kinds x parameters
    assert sum(c.fault is None for c in cases) == 96
    faults = Counter((c.fault.kind, c.fault.parameter) for c in cases if c.fault)
    assert set(faults.values()) == {32}
    assert Counter(c.duration for c in cases) == dict.fromkeys(DURATIONS, 48)
    assert Counter(c.fault.axis for c in cases if c.fault) == {"x": 96, "y": 96} or all(
        60 <= n <= 132 for n in Counter(c.fault.axis for c in cases if c.fault).values()
    )
    for c in cases:
        if c.fault is not None:
            low, high = HEALTHY_START, HEALTHY_START + 0.6 * (c.duration - HEALTHY_START)
            assert low <= c.fault.onset <= high + 1e-3
    names = [c.name for c in cases]
    assert len(set(names)) == len(names)
    no_ref = sum(not c.q_ref for c in cases) / len(cases)
    assert 0.15 < no_ref < 0.35  # a quarter drawn


def test_machines_vary_within_the_stated_ranges() -> None:
    cases = recording_set(3, per_group=6, controllers=("pd_ff",), trajectories=("multisine",))
    base = cases[0].plant().__class__  # PlantParams
    assert base.__name__ == "PlantParams"
    from plant.model import xy_table_realistic

    nominal = xy_table_realistic()
    for c in cases:
        p = c.plant()
        for name in ("x", "y"):
            a, n = p.axis(name), nominal.axis(name)
            assert 0.75 <= a.coulomb_pos / n.coulomb_pos <= 1.25
            assert a.stribeck_pos == pytest.approx(0.4 * a.coulomb_pos)
            assert 0.75 <= a.viscous_neg / n.viscous_neg <= 1.25
            assert 0.85 <= a.mass / n.mass <= 1.15
            assert 0.1 <= a.force_noise <= 0.5
            assert a.encoder_resolution in (1e-6, 2e-6, 5e-6)
            assert a.stiffness == n.stiffness  # the belt stays


def test_faults_and_truth() -> None:
    case = quick_recording_set()[1]
    value = case.plant().axis("x").coulomb_pos
    (step,) = case.faults()
    assert (step.axis, step.parameter, step.t_start, step.factor) == ("x", "coulomb", 28.0, 1.6)
    truth = case.truth()
    assert truth["kind"] == "break" and truth["value_before"] == value
    assert truth["value_end"] == pytest.approx(1.6 * value)
    wear = replace(
        case,
        fault=RecordingFault(kind="wear", axis="y", parameter="periodic", onset=25.0, size=1.0),
    )
    sin, cos = wear.faults()
    a = wear.plant().axis("y")
    # rises by size x value over the 20 s left: both coefficients, the phase kept
    assert sin.rate * 20.0 == pytest.approx(a.periodic_sin_pos)
    assert cos.rate * 20.0 == pytest.approx(a.periodic_cos_pos)
    t = wear.truth()
    amp = math.hypot(a.periodic_sin_pos, a.periodic_cos_pos)
    assert t["value_before"] == pytest.approx(amp) and t["rate"] == pytest.approx(amp / 20.0)
    # the wear holds its end value past the recording's end (a batch runs to its longest
    # case): unbounded, a 30-s case's +88 % Coulomb wear diverged the batch at 144 s
    end = sin.delta_at(np.array([wear.duration, wear.duration + 135.0]))
    assert end.tolist() == pytest.approx([a.periodic_sin_pos, a.periodic_sin_pos])
    assert quick_recording_set()[0].truth()["kind"] == "none"
    assert quick_recording_set()[0].faults() == ()


@pytest.mark.slow
def test_a_break_shows_in_the_recorded_force_by_its_size() -> None:
    case = quick_recording_set()[1]
    faulted = replace(case, duration=4.0, fault=replace(case.fault, onset=2.5, size=1.0))
    healthy = replace(faulted, fault=None)
    (s_f, truth), (s_h, _) = generate_recording(faulted), generate_recording(healthy)
    assert s_f.n_samples == 4000 and s_f.q_ref is not None
    t = s_f.t
    # the same seed: identical up to the onset
    np.testing.assert_array_equal(s_f.f[t < 2.5], s_h.f[t < 2.5])
    # after it the x drive pushes the extra Coulomb force against the motion
    # (measured 9.04 N against 9.09 N of added friction)
    sign = np.sign(np.gradient(s_h.q[:, 0], t))
    after = t > 3.0
    extra = np.mean((s_f.f[after, 0] - s_h.f[after, 0]) * sign[after])
    assert extra == pytest.approx(truth["value_before"], rel=0.1)


@pytest.mark.slow
def test_a_batch_is_the_cases_simulated_together_and_cut_to_their_length() -> None:
    base = quick_recording_set()
    short = [replace(c, duration=2.0, fault=None) for c in base[:2]]
    longer = [replace(short[0], duration=3.0), short[1]]
    (group_a,) = batches(short, seed=5)
    (group_b,) = batches(longer, seed=5)
    assert group_a.seed == group_b.seed
    out_a, out_b = generate_batch(group_a), generate_batch(group_b)
    assert out_b[0][1].n_samples == 3000 and out_b[1][1].n_samples == 2000
    # the simulation is causal: the 3 s run's first 2 s are the 2 s run
    np.testing.assert_array_equal(out_b[0][1].f[:2000], out_a[0][1].f)
    np.testing.assert_array_equal(out_b[1][1].q, out_a[1][1].q)
    # each run is its own machine
    assert not np.array_equal(out_a[0][1].f, out_a[1][1].f)


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["pid_ff", "pd_ff", "adaptive", "pid"])
def test_every_controller_tracks_and_the_recording_format_follows_the_case(controller) -> None:
    case = replace(
        quick_recording_set()[0],
        controller=controller,
        trajectory="mixed",
        duration=2.0,
        sample_rate=500.0,
        q_ref=controller != "pd_ff",
    )
    samples, truth = generate_recording(case)
    assert samples.n_samples == 1000 and samples.dt == pytest.approx(2e-3)
    assert (samples.q_ref is None) == (controller == "pd_ff")
    assert samples.v is None and not samples.extra  # what a drive logs: no estimates, no truth
    q_d = trajectory("mixed").sample(samples.t)[0]
    # measured at most 0.27, 0.33, 0.15 mm (pid_ff, pd_ff, adaptive: the model does most of
    # the work) and 6.1 mm (PID alone) after 0.5 s
    bound = 10e-3 if controller == "pid" else 1e-3
    assert np.abs(q_d - samples.q)[samples.t > 0.5].max() < bound
    assert truth["controller"] == controller and truth["sample_rate"] == 500.0


@pytest.mark.parametrize(
    ("factory", "match"),
    [
        (
            lambda: RecordingFault(
                kind="crack", axis="x", parameter="coulomb", onset=1.0, size=0.5
            ),
            "fault kind must be one of",
        ),
        (
            lambda: RecordingFault(kind="wear", axis="x", parameter="sqrt", onset=1.0, size=0.5),
            "fault parameter must be one of",
        ),
        (
            lambda: RecordingFault(kind="wear", axis="x", parameter="viscous", onset=1.0, size=-1),
            "fault size must be",
        ),
        (lambda: replace(quick_recording_set()[1], duration=20.0), "must lie inside"),
        (lambda: replace(quick_recording_set()[0], sample_rate=300.0), "sample_rate must be"),
        (lambda: replace(quick_recording_set()[0], controller="mpc"), "controller must be one of"),
        (lambda: replace(quick_recording_set()[0], trajectory="spiral"), "trajectory must be"),
        (lambda: recording_set(durations=(15.0,)), r"durations must be > 20 \[s\]"),
        (lambda: recording_set(controllers=("pid_ff", "pid_ff")), "controllers must be distinct"),
        (lambda: recording_set(per_group=0), "per_group must be an integer >= 1"),
        (lambda: recording_set(healthy_share=1.5), r"healthy_share must be in \[0, 1\]"),
        (lambda: trajectory("spiral"), "trajectory must be one of"),
    ],
)
def test_bad_cases_are_refused(factory, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        factory()


def test_cases_are_plain_frozen_values() -> None:
    case = RecordingCase(
        controller="pid_ff",
        trajectory="multisine",
        duration=30.0,
        fault=None,
        seed=1,
        plant_overrides=[("coulomb_x", 9)],
    )
    assert case.plant_overrides == (("coulomb_x", 9.0),)
    assert case.plant().axis("x").coulomb_neg == 9.0
    assert hash(case) == hash(replace(case))
    with pytest.raises(AttributeError):
        case.duration = 3.0  # type: ignore[misc]
