"""Benchmark of ``torquewatch explain``: speed, confusion table, smallest amplitude found.

    python bench/bench_explain.py            # speed: 30 s, 1 kHz, two axes; time per candidate
    python bench/bench_explain.py --table    # confusion table on the concealed set (minutes)
    python bench/bench_explain.py --calibrate  # thresholds from clean recordings (minutes)

The concealed set is tests/test_api_explain_cases.py (seeded; the cases here use seeds
the tests do not use). Prints plain text; the README quotes it.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_api_explain_cases import CONTROLLERS, EFFECTS, Case, generate  # noqa: E402

from api.discrepancy import explain  # noqa: E402


def speed() -> None:
    case = Case(controller="pid_ff", task="mixed", seed=900, duration=30.0,
                effects=(("periodic", "x", 1.0), ("drift", "y", 1.0)))
    (samples, _), = generate([case])
    started = time.perf_counter()
    doc = explain([samples]).document
    total = time.perf_counter() - started
    print(f"explain of a {samples.t[-1] - samples.t[0]:.0f} s, "
          f"{1 / samples.dt:.0f} Hz, {samples.n_dof}-axis recording: {total:.2f} s")
    print("findings:", [(f["axis"], f["physics"]) for f in doc["findings"]])
    print("time per candidate (all axes, all greedy steps) [s]:")
    for name, sec in sorted(doc["timing"]["per_candidate"].items(), key=lambda kv: -kv[1]):
        print(f"  {name:18s} {sec:6.3f}")


def _name(f: dict) -> str:
    return "|".join(f["candidates"]) if f["physics"] == "ambiguous" else f["physics"]


def table(scales: tuple[float, ...], task: str, duration: float,
          effects: tuple[str, ...] = EFFECTS, clean: bool = True) -> None:
    rows = []
    for ctl in CONTROLLERS:
        cases = [Case(controller=ctl, task=task, seed=700 + k, duration=duration)
                 for k in range(3)] if clean else []
        cases += [Case(controller=ctl, task=task, effects=((e, a, s),), seed=800,
                       duration=duration) for e in effects for a in ("x", "y") for s in scales]
        for case, (samples, truth) in zip(cases, generate(cases), strict=True):
            doc = explain([samples]).document
            found = [(f["axis"], _name(f)) for f in doc["findings"]]
            rows.append((case, found, truth, doc))
            print(case.label, found, flush=True)
    print()
    print("| controller | effect | axis | amplitude | found | parameters (found / true) "
          "| held-out rel. error before -> after |")
    print("|---|---|---|---|---|---|---|")
    for case, found, truth, doc in rows:
        h = doc["heldout"]
        if case.effects:
            e, a, s = case.effects[0]
            ok = any(ax == a and e in name.split("|") for ax, name in found)
            params = next((f["parameters"] for f in doc["findings"] if f["axis"] == a
                           and e in _name(f).split("|")), {})
            shown = {k: round(v, 4) for k, v in params.items() if isinstance(v, float)}
            tr = {k: (round(v, 4) if isinstance(v, float) else v)
                  for k, v in truth[(e, a)].items()}
        else:
            e, a, s, ok, shown, tr = "clean", "-", 0.0, not found, {}, {}
        print(f"| {case.controller} | {e} | {a} | {s:g} | "
              f"{'yes' if ok else 'NO'} {found if not ok or not case.effects else ''} | "
              f"{shown} / {tr} | {h['relative_error_before']:.3%} -> "
              f"{h['relative_error_after']:.3%} |")
    print()
    print("confusion (true effect x found physics, all controllers and axes):")
    conf: dict[str, dict[str, int]] = {}
    for case, found, _, _ in rows:
        true = case.effects[0][0] if case.effects else "clean"
        names = [n for _, n in found] or ["nothing"]
        for n in names:
            conf.setdefault(true, {}).setdefault(n, 0)
            conf[true][n] += 1
    for true, got in conf.items():
        print(f"  {true:18s} {got}")


def calibrate(seeds: tuple[int, ...], duration: float) -> None:
    """Largest held-out gain and removed SSE share of every candidate on clean recordings
    of every controller and task (first greedy step), and the thresholds they give."""
    from test_api_explain_cases import TASKS

    import api.discrepancy as d

    cases = [Case(controller=c, task=t, seed=s, duration=duration)
             for c in CONTROLLERS for t in TASKS for s in seeds]
    worst: dict[str, tuple[float, float, str]] = {}
    n_found = 0
    for case, (samples, _) in zip(cases, generate(cases), strict=True):
        doc = explain([samples]).document
        n_found += len(doc["findings"])
        for key, v in doc["searched"][0].items():
            name = key.rsplit("_", 1)[0]
            share = v["share"] if (v["gain"] > d.GAIN_MIN
                                   and v["gain_robust"] > 0.5 * d.GAIN_MIN) else 0.0
            g, sh, _ = worst.get(name, (-1.0, 0.0, ""))
            worst[name] = (max(g, v["gain"]), max(sh, share),
                           case.label if share > sh else worst.get(name, (0, 0, ""))[2])
    print(f"{len(cases)} clean recordings ({len(CONTROLLERS)} controllers x {len(TASKS)} "
          f"tasks x seeds {seeds}, {duration:g} s each); findings with the current "
          f"thresholds: {n_found}")
    print(f"{'candidate':18s} {'max gain':>9s} {'max share (gain passing)':>25s}  "
          f"{'threshold = max(2 x share, floor)':>34s}  worst case")
    for name, (g, sh, where) in sorted(worst.items()):
        print(f"{name:18s} {g:9.3f} {sh:25.2e}  {max(2 * sh, d.SHARE_FLOOR):34.1e}  {where}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--table", action="store_true")
    parser.add_argument("--calibrate", action="store_true")
    parser.add_argument("--seeds", default="100,101")
    parser.add_argument("--scales", default="1.0")
    parser.add_argument("--task", default="varying_circle")
    parser.add_argument("--duration", type=float, default=16.0)
    parser.add_argument("--effects", default=",".join(EFFECTS),
                        help="effects of the table (comma-separated); with a subset, "
                             "no clean recordings")
    args = parser.parse_args()
    if args.calibrate:
        calibrate(tuple(int(x) for x in args.seeds.split(",")), args.duration)
    elif args.table:
        chosen = tuple(args.effects.split(","))
        table(tuple(float(x) for x in args.scales.split(",")), args.task, args.duration,
              chosen, clean=set(chosen) == set(EFFECTS))
    else:
        speed()
