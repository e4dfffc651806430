"""Regenerate the stand CSV fixtures from the simulated stand's physics (gamma = 8.9, idle 3 W).

    .venv/bin/python tests/trials/stand_csv/make_fixtures.py

Four logs in the styles `bench calibrate --from-csv` reads:
- rcb_steps_gf.csv: RCbenchmark step test, one averaged row per step, thrust in gf, extra columns
- tyto_continuous_n.csv: Tyto Flight Stand continuous log at 100 Hz, thrust in N
- rcb_steps_kgf.csv: one averaged row per step, thrust in kgf, some empty cells
- continuous_bom_us_gf.csv: UTF-8 BOM, `ESC signal (us)`, no power column (V*I), pusher (negative thrust)
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from bench.sim.stand.constants import StandSimParams
from bench.sim.stand.physics import StandPhysics

HERE = Path(__file__).parent
G = 9.80665e-3  # N per gf
STEPS = [1150, 1300, 1400, 1500, 1600, 1700, 1800, 1900, 2000]
RATE_HZ = 100


def run(seed: int, hold_s: float) -> list[tuple[float, int, dict[str, float]]]:
    """(t, throttle, readings) at RATE_HZ, each step held ``hold_s`` after a short settle at 1000 us."""
    ph = StandPhysics(StandSimParams(), seed)
    dt = 1.0 / RATE_HZ
    ph.tare()
    out = []
    for thr in STEPS:
        for _ in range(round(hold_s * RATE_HZ)):
            ph.step(dt, thr)
            out.append((ph.t_s, thr, ph.read(thr)))
    return out


def averaged(rows: list[tuple[float, int, dict[str, float]]], settle_s: float, hold_s: float):
    per = round(hold_s * RATE_HZ)
    skip = round(settle_s * RATE_HZ)
    for k, thr in enumerate(STEPS):
        chunk = rows[k * per + skip : (k + 1) * per]
        mean = {key: sum(r[2][key] for r in chunk) / len(chunk) for key in chunk[0][2]}
        power = sum(r[2]["voltage_v"] * r[2]["current_a"] for r in chunk) / len(chunk)
        yield chunk[-1][0], thr, mean, power


def write(path: Path, header: list[str], rows: list[list[object]], bom: bool = False) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    path.write_text(("\ufeff" if bom else "") + buf.getvalue(), encoding="utf-8")


def main() -> None:
    rows = run(seed=11, hold_s=3.0)
    header = [
        "Time (s)",
        "ESC signal (µs)",
        "Servo 1 (µs)",
        "Acc X (g)",
        "Torque (N·m)",
        "Thrust (gf)",
        "Voltage (V)",
        "Current (A)",
        "Motor Electrical Speed (RPM)",
        "Electrical Power (W)",
        "Mechanical Power (W)",
        "Overall Efficiency (gf/W)",
    ]
    out = []
    for t, thr, m, p in averaged(rows, 1.5, 3.0):
        out.append(
            [
                f"{t:.3f}",
                thr,
                1500,
                "",
                f"{m['torque_n_m']:.4f}",
                f"{m['thrust_n'] / G:.2f}",
                f"{m['voltage_v']:.3f}",
                f"{m['current_a']:.3f}",
                f"{m['rpm']:.0f}",
                f"{p:.3f}",
                "",
                f"{m['thrust_n'] / G / p:.3f}",
            ]
        )
    write(HERE / "rcb_steps_gf.csv", header, out)

    out = [
        [f"{t:.3f}", thr, f"{m['voltage_v']:.3f}", "", f"{m['thrust_n'] / 9.80665:.5f}", f"{m['current_a']:.3f}"]
        for t, thr, m, _ in averaged(run(seed=12, hold_s=3.0), 1.5, 3.0)
    ]
    write(
        HERE / "rcb_steps_kgf.csv",
        ["Time (s)", "ESC signal (µs)", "Voltage (V)", "Torque (N·m)", "Thrust (kgf)", "Current (A)"],
        out,
    )

    rows = run(seed=13, hold_s=2.0)
    write(
        HERE / "tyto_continuous_n.csv",
        [
            "Time (s)",
            "ESC signal (µs)",
            "Thrust (N)",
            "Torque (N·m)",
            "Voltage (V)",
            "Current (A)",
            "Electrical Power (W)",
            "Motor Optical Speed (RPM)",
        ],
        [
            [
                f"{t:.3f}",
                thr,
                f"{m['thrust_n']:.4f}",
                f"{m['torque_n_m']:.4f}",
                f"{m['voltage_v']:.3f}",
                f"{m['current_a']:.3f}",
                f"{m['voltage_v'] * m['current_a']:.3f}",
                f"{m['rpm']:.0f}",
            ]
            for t, thr, m in rows
        ],
    )

    rows = run(seed=14, hold_s=2.0)
    write(
        HERE / "continuous_bom_us_gf.csv",
        ["Time (s)", "ESC signal (us)", "Thrust (gf)", "Voltage (V)", "Current (A)", "Comment"],
        [
            [f"{t:.2f}", thr, f"{-m['thrust_n'] / G:.1f}", f"{m['voltage_v']:.2f}", f"{m['current_a']:.2f}", ""]
            for t, thr, m in rows
        ],
        bom=True,
    )


if __name__ == "__main__":
    main()
