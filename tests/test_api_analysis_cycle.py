"""analyze on a repeating motion: estimates compared phase by phase (api.cycle)."""

from __future__ import annotations

import numpy as np
import pytest

from api.analysis import analyze
from api.cycle import aligned_grid, reference_cycle, reference_offset, refine_period
from api.machine_config import machine_config_from_mapping
from api.testset import generate_recording, recording_set
from monitor import MonitorSettings
from monitor.channels import Channel
from plant.recording import write_recording
from tests._testset_cases import GEOMETRY, analyzed_alone, made_alone


def _moves(period: float, t: np.ndarray) -> np.ndarray:
    """A speed profile of four moves with dwells per cycle (sharp features)."""
    u = np.mod(t, period) / period
    return np.where(np.mod(4.0 * u, 1.0) < 0.55, np.sin(np.pi * np.mod(4.0 * u, 1.0) / 0.55),
                    0.0) * (1.0 + 0.3 * (np.floor(4.0 * u) % 2))


def test_the_period_of_sharp_moves_is_refined_to_milliseconds_and_a_slow_swing_is_vaguer():
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 120.0, 0.1)
    period, unc = refine_period(_moves(7.213, t) + rng.normal(0, 0.01, t.size), 0.1, 7.2)
    assert abs(period - 7.213) < 2e-3
    assert unc < 2e-3
    swing = 1.0 + 0.2 * np.sin(2 * np.pi * t / 20.0) + rng.normal(0, 0.01, t.size)
    p_swing, unc_swing = refine_period(swing, 0.1, 20.0)
    assert abs(p_swing - 20.0) < 0.05
    assert unc_swing > 5 * unc  # a flat minimum determines its period worse


def test_the_aligned_grid_divides_the_period_or_is_refused_where_its_phase_would_drift():
    g = aligned_grid(7.2, 0.01, 1.0, 0.5, 60.0)
    assert g.n_phases * g.step == pytest.approx(7.2)
    assert g.window == pytest.approx(2 * g.step)  # the window keeps its two steps
    assert 0.5 / 1.5 <= g.step <= 0.5 * 1.5
    # 0.02 s of uncertainty per cycle over 25 cycles is 0.5 s: more than a tenth of a step
    assert aligned_grid(7.2, 0.01, 0.5, 0.5, 180.0, uncertainty=0.02) is None
    assert aligned_grid(0.01, 0.01, 0.5, 0.5, 60.0) is None  # no step fits


def _table(n_cycles: int, phases: int, bias: float, noise: float, change: float = 0.0,
           at: int | None = None):
    rng = np.random.default_rng(5)
    k = np.arange(n_cycles * phases)
    value = 8.0 + bias * np.sin(2 * np.pi * (k % phases) / phases) ** 3
    value = value + rng.normal(0.0, noise, k.size)
    if at is not None:
        value[at:] += change
    theta = value[:, None]
    std = np.full_like(theta, noise)
    exc = np.ones_like(theta)
    return k * 0.5, theta, std, exc


def test_a_phase_dependent_bias_is_compared_phase_by_phase_and_a_steady_one_is_not():
    chans = (Channel(axis="x", parameter="coulomb", sources=(0,)),)
    grid = aligned_grid(7.5, 0.01, 0.5, 0.5, 60.0)
    assert grid.n_phases == 15
    t, theta, std, exc = _table(8, 15, bias=1.0, noise=0.05)
    ref = reference_cycle(t, 0.0, theta, std, exc, 7.5, chans, 0.05, 20, n_min=40, n_max=40)
    assert ref is not None and ref.reference_rows == 15 and ref.n_rows == 40
    p = ref.parameters["coulomb_x"]
    assert p["scatter"] < 0.15 < 0.3 < p["plain_scatter"]
    assert np.all(ref.excitation[:15, 0] == 0.0)  # the reference itself is not compared
    assert abs(p["level"] - np.mean(theta[:15, 0])) < 1e-12
    # no bias to remove: the phase-matched difference only adds the reference's noise
    t, theta, std, exc = _table(8, 15, bias=0.0, noise=0.05)
    assert reference_cycle(t, 0.0, theta, std, exc, 7.5, chans, 0.05, 20, n_min=40,
                           n_max=40) is None


def test_a_change_inside_the_reference_cycle_is_told_apart_from_a_steady_baseline():
    chans = (Channel(axis="x", parameter="coulomb", sources=(0,)),)
    settings = MonitorSettings()
    t, theta, std, exc = _table(8, 15, bias=1.0, noise=0.05, change=1.2, at=10)
    ref = reference_cycle(t, 0.0, theta, std, exc, 7.5, chans, 0.05, 20, n_min=40, n_max=40)
    hit = reference_offset(ref, chans, settings.min_change_for)
    # 10 of 15 phases of the reference are before the change: of the 25 baseline
    # estimates after it (phases 0-14, then 0-9), 20 differ from their reference by 1.2
    assert hit["coulomb_x"]["change"] == pytest.approx(1.2 * 20 / 25, abs=0.1)
    t, theta, std, exc = _table(8, 15, bias=1.0, noise=0.05)
    ref = reference_cycle(t, 0.0, theta, std, exc, 7.5, chans, 0.05, 20, n_min=40, n_max=40)
    assert reference_offset(ref, chans, settings.min_change_for) == {}


@pytest.fixture(scope="module")
def moves(tmp_path_factory):
    """60 s of point-to-point moves with dwell (a 7.2-s cycle) under PD + feed-forward:
    the fresh set's (seed 1) recording 105 made alone, x's Coulomb friction up 61 % at
    42.7 s."""
    case = next(c for c in recording_set(seed=1, per_group=6) if c.index == 105)
    samples, truth = generate_recording(case)
    path = tmp_path_factory.mktemp("moves") / "moves.parquet"
    write_recording(samples, path)
    return path, truth


@pytest.mark.slow
def test_repeated_moves_are_compared_phase_by_phase_and_a_break_is_still_found(moves):
    path, truth = moves
    config = machine_config_from_mapping(GEOMETRY)
    report = analyze([path], machine_config=config, workers=1)
    cycle = report.chosen["cycle"]
    assert abs(cycle["period"] - 7.2) < 0.01
    assert cycle["n_phases"] * cycle["step"] == pytest.approx(cycle["period"], abs=0.01)
    assert report.config.window == pytest.approx(cycle["window"])
    # y's Coulomb estimates follow the moves: phase by phase they scatter 3 times less
    # (measured 0.049 against 0.17 N)
    y = cycle["parameters"]["coulomb_y"]
    assert y["scatter"] < y["plain_scatter"] / 3.0
    assert report.health["y"]["status"] == "healthy"
    [alarm] = report.alarms
    assert (alarm["axis"], alarm["parameter"], alarm["kind"]) == ("x", "coulomb", "break")
    assert abs(alarm["onset"] - truth["onset"]) < 3.0
    # the default rule's baseline (here grown to half the recording for 20 excited
    # estimates), never longer for the comparison
    assert report.chosen["baseline"]["t_end"] <= 60.0 / 2.0


@pytest.mark.slow
def test_an_axis_the_default_baseline_cannot_decide_is_decided_from_two_cycles(
        tmp_path_factory):
    # a healthy 120-s circle whose speed swings (20-s cycle), PID + feed-forward, no q_ref:
    # the fresh set's (seed 1) recording 4 made alone
    path, truth = made_alone(tmp_path_factory, 1, 6, 4)
    assert truth["kind"] == "none"
    report = analyze([path], machine_config=machine_config_from_mapping(GEOMETRY),
                     workers=1, out_dir=tmp_path_factory.mktemp("report"))
    longer = report.chosen["longer_baseline"]
    assert longer["axes"] == ["y"]
    # y's plot and trends come from the longer baseline's own estimates and monitor
    assert set(report.axis_series) == {"y"}
    y_table, y_result, _ = report.axis_series["y"]
    assert int(np.count_nonzero(y_table.baseline)) == longer["n_estimates"]
    assert int(np.count_nonzero(report.estimates.baseline)) < longer["n_estimates"]
    assert y_result.level.shape[0] == y_table.n_rows
    assert any(p.name == "trend_y.png" and p.stat().st_size > 10_000 for p in report.files)
    assert longer["t_end"] == pytest.approx(40.0, abs=0.1)  # two cycles, a third of it
    y = report.health["y"]
    assert (y["status"], y["decided_by"]) == ("healthy", "longer_baseline")
    assert "decided with a longer baseline" in y["reason"]
    # x's periodic amplitude is not resolved even so: it keeps its answer
    assert report.health["x"]["status"] == "not_enough_baseline"
    assert report.alarms == ()


@pytest.mark.slow
def test_a_fault_inside_the_longer_baseline_leaves_its_axis_undecided(tmp_path_factory):
    # a 180-s mix (40-s cycle) whose y viscous friction drops 28 % at 31.8 s, inside the
    # longer baseline of two cycles (80 s): the seed-0 set's tuning recording 44 made alone
    report, truth = analyzed_alone(tmp_path_factory, 0, 12, 44)
    assert (truth["axis"], truth["parameter"]) == ("y", "viscous")
    assert report.chosen["longer_baseline"]["t_end"] > truth["onset"]
    assert report.health["y"]["status"] == "not_enough_baseline"
    assert report.health["y"].get("decided_by") is None
    assert (report.health["x"]["status"], report.health["x"]["decided_by"]) == (
        "healthy", "longer_baseline")
    assert report.alarms == ()


def test_one_cycle_compares_later_estimates_only_at_the_phases_its_baseline_compared():
    chans = (Channel(axis="x", parameter="coulomb", sources=(0,)),)
    t, theta, std, exc = _table(8, 15, bias=1.0, noise=0.05)
    # the reference cycle (rows 0-14) and 5 compared estimates after it (phases 0-4)
    seen = reference_cycle(t, 0.0, theta, std, exc, 7.5, chans, 0.05, 5, n_min=20,
                           n_max=20, seen_only=True)
    plain = reference_cycle(t, 0.0, theta, std, exc, 7.5, chans, 0.05, 5, n_min=20,
                            n_max=20)
    assert seen.n_rows == plain.n_rows == 20 and seen.reference_rows == 15
    later = np.arange(20, t.size)
    at_seen = later % 15 < 5
    # the phases 5-14 are not compared (their values kept, for dating a change in them)
    np.testing.assert_array_equal(seen.unseen[later, 0], ~at_seen)
    assert not seen.unseen[:20].any() and plain.unseen is None
    np.testing.assert_array_equal(seen.theta, plain.theta)
    np.testing.assert_array_equal(seen.excitation, plain.excitation)


@pytest.mark.slow
def test_a_late_wear_is_found_from_one_cycle_where_two_do_not_fit_in_half_the_recording(
        tmp_path_factory):
    # a 120-s mix (40-s cycle), PD + feed-forward, whose x Coulomb friction wears by 70 %
    # from 71.1 s: the default baseline (the first third) cannot resolve x, and two cycles
    # (80 s) do not fit in half of it; the seed-2 set's recording 117 made alone (before
    # the one-cycle baseline: not_enough_baseline)
    report, truth = analyzed_alone(tmp_path_factory, 2, 6, 117)
    assert (truth["kind"], truth["axis"], truth["parameter"]) == ("wear", "x", "coulomb")
    longer = report.chosen["longer_baseline"]
    assert "one estimate every half window" in longer["reason"]
    assert 40.0 < longer["t_end"] <= 60.0  # the reference cycle and 20 estimates
    x = report.health["x"]
    assert (x["status"], x["decided_by"]) == ("wear", "longer_baseline")
    (alarm,) = report.alarms
    assert (alarm["axis"], alarm["parameter"], alarm["kind"]) == ("x", "coulomb", "wear")
    assert abs(alarm["onset"] - truth["onset"]) < 15.0  # measured: +0.9 s
    # the end of the recording is at phases the baseline did not compare: y says so
    assert "not compared" in report.health["y"]["reason"]
