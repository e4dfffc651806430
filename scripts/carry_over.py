"""The 20 cm take-off table of docs/results.md: the soft gains, the fixed X, and the payload carried over.

    python scripts/carry_over.py            # 1 kg at 20 cm on +x, +y and the diagonal, seeds 0-2

Each row is :func:`bench.trials.sweep.carry_over.fly_carried_over` (four lockstep flights).
"""

from __future__ import annotations

import argparse

from bench.trials.sweep.carry_over import fly_carried_over


def _fmt(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--distance", type=float, default=0.20, help="payload distance from the centre, m")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    args = parser.parse_args()
    header = (
        "payload (1 kg) at",
        "seed",
        "fixed X, bench-i50",
        "morphing, bench-i50, no prior",
        "first flight (bench): estimate, kg; take-off command to the morphed hold, s",
        "second flight (bench-i50, primed): take-off tilt, deg",
        "take-off command to the morphed hold, s",
        "hold power / true optimum",
    )
    print("| " + " | ".join(header) + " |")
    print("|" + " --- |" * len(header))
    for direction in ("+x", "+y", "diagonal"):
        for seed in args.seeds:
            r = fly_carried_over(direction, args.distance, seed)
            second = f"crashed: {r.second_crash}" if r.second_crash else _fmt(r.second_takeoff_tilt_deg, ".1f")
            cells = (
                f"{round(100 * args.distance)} cm {direction}",
                str(seed),
                r.fixed_crash or "flies",
                r.morphing_crash or "flies",
                f"{_fmt(r.estimate_mass_kg, '.3f')}; {_fmt(r.first_morphed_after_s, '.2f')}",
                second,
                _fmt(r.second_morphed_after_s, ".2f"),
                _fmt(r.power_over_optimum, ".4f"),
            )
            print("| " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
