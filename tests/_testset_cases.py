"""Recordings of the scored test set (api.testset) made alone, for the analyze tests."""

from __future__ import annotations

import math

from api.testset import generate_recording, recording_set
from plant.recording import write_recording

#: The test set's machine config: one periodic-disturbance cycle per 0.12 m pulley turn.
GEOMETRY = {"model": {"spatial_frequency": 2.0 * math.pi / 0.12}}


def made_alone(tmp_path_factory, seed: int, per_group: int, index: int, **kwargs):
    """Recording `index` of ``recording_set(seed, per_group=per_group, **kwargs)``,
    simulated alone and written to a parquet file: (path, truth)."""
    case = next(c for c in recording_set(seed=seed, per_group=per_group, **kwargs)
                if c.index == index)
    samples, truth = generate_recording(case)
    path = tmp_path_factory.mktemp(f"set{seed}_{index}") / "recording.parquet"
    write_recording(samples, path)
    return path, truth


def analyzed_alone(tmp_path_factory, seed: int, per_group: int, index: int, **kwargs):
    """:func:`made_alone`'s recording analysed at analyze's defaults with the test set's
    machine config (GEOMETRY), as the campaign does: (report, truth)."""
    from api.analysis import analyze
    from api.machine_config import machine_config_from_mapping

    path, truth = made_alone(tmp_path_factory, seed, per_group, index, **kwargs)
    return analyze([path], machine_config=machine_config_from_mapping(GEOMETRY),
                   workers=1), truth
