"""The recording test set (issue 7, item 6): cost of making and analysing it, and its table.

Printed (figures, no assertions):

1. Simulation: wall time per control period of one test-set batch (one controller and
   trajectory, ``--runs`` machines of the realistic table) for each controller, and the
   same for one run alone: what vectorizing over runs saves.
2. Analysis: wall time of ``analyze`` (at its defaults, with the machine's spatial
   frequency) on one 60 s and one 180 s recording, in seconds per recorded minute.
3. With ``--campaign``: the recordings campaign itself (:mod:`api.campaign_recordings`,
   ``--per-group`` recordings per controller, trajectory and part) into ``--out``, and
   its summary table, per part (tuning, held-out).

    python bench/bench_recordings.py                 # 1 and 2 (about a minute)
    python bench/bench_recordings.py --campaign      # plus the full set (about 40 min)
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from api.campaign_recordings import (  # noqa: E402
    RecordingCampaignSpec,
    recordings_summary_text,
    run_recordings_campaign,
)
from api.testset import (  # noqa: E402
    CONTROLLERS,
    batches,
    generate_batch,
    quick_recording_set,
    recording_set,
)


def simulation_speed(n_runs: int, duration: float) -> list[tuple[str, float, float]]:
    """(controller, us per period for n_runs runs, us per period for one run)."""
    out = []
    for controller in CONTROLLERS:
        cases = [replace(c, duration=duration, fault=None, controller=controller)
                 for c in recording_set(0, per_group=n_runs, controllers=(controller,),
                                        trajectories=("varying_circle",), parts=("tuning",))]
        times = []
        for group in (batches(cases)[0], batches(cases[:1])[0]):
            t0 = time.perf_counter()
            generate_batch(group)
            times.append((time.perf_counter() - t0) / (duration / 1e-3) * 1e6)
        out.append((controller, times[0], times[1]))
    return out


def analysis_speed(durations: tuple[float, ...]) -> list[tuple[float, float]]:
    """(recorded seconds, analyze wall seconds) for a PID+FF varying-circle recording."""
    from api.analysis import analyze
    from plant.recording import write_recording

    spec = RecordingCampaignSpec()
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        config = Path(tmp) / "machine.toml"
        config.write_text(f"[model]\nspatial_frequency = {spec.spatial_frequency_value()!r}\n")
        base = quick_recording_set()[1]
        cases = [replace(base, duration=d, index=i) for i, d in enumerate(durations)]
        for case, samples, _ in generate_batch(batches(cases)[0]):
            path = Path(tmp) / f"r{case.index}.parquet"
            write_recording(samples, path)
            t0 = time.perf_counter()
            analyze([path], machine_config=config, workers=1, plots=False)
            out.append((case.duration, time.perf_counter() - t0))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=24, help="runs per simulated batch")
    parser.add_argument("--campaign", action="store_true", help="run the full recordings set")
    parser.add_argument("--per-group", type=int, default=12)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--out", default="torquewatch-out/bench-recordings")
    args = parser.parse_args(argv)
    print(f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}")
    print(f"\n1. Simulation of one batch, 10 s of the varying circle ({args.runs} runs vs 1):")
    for controller, batch_us, single_us in simulation_speed(args.runs, 10.0):
        print(f"   {controller:9s} {batch_us:7.0f} us per period for {args.runs} runs "
              f"({batch_us / args.runs:5.1f} us per run-period); one run alone {single_us:5.0f} "
              f"us: x{single_us * args.runs / batch_us:.1f} from vectorizing")
    print("\n2. analyze on one recording (PID+FF, varying circle, 1 kHz):")
    for duration, seconds in analysis_speed((60.0, 180.0)):
        print(f"   {duration:5.0f} s recording: {seconds:5.1f} s "
              f"({seconds / (duration / 60.0):.2f} s per recorded minute)")
    if args.campaign:
        spec = RecordingCampaignSpec(per_group=args.per_group)
        t0 = time.perf_counter()
        result = run_recordings_campaign(spec, args.out, workers=args.workers)
        print(f"\n3. Recordings campaign, {len(result.rows)} recordings "
              f"({time.perf_counter() - t0:.0f} s):")
        print(recordings_summary_text(result.summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
