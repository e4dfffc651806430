"""PX4 ULogs for the tests, written with pyulog's own writer (``ULog.write_ulog``) from a bench recording
of the simulated vehicle: the topics and fields a PX4 of the chosen style logs (``msg/*.msg``)."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
from pyulog import ULog

from bench.telemetry.reader import open_recording

#: (type, name, array size) per field, after the uint64 timestamp, as PX4's msg files define them
Fields = list[tuple[str, str, int]]
_NUMPY = {"uint64_t": np.uint64, "float": np.float32, "uint8_t": np.uint8, "bool": np.int8, "uint16_t": np.uint16}


def build_ulog(
    topics: dict[str, tuple[Fields, dict[str, np.ndarray]]],
    params: dict[str, float | int],
    info: dict[str, str | int],
    messages: list[tuple[int, int, str]] = (),  # type: ignore[assignment]
) -> ULog:
    """A ULog of ``topics`` (name -> (fields, flat column -> values), 'timestamp' in us), ready to write."""
    ulog = ULog(None)
    ulog._file_version = 1
    ulog._start_timestamp = 0
    for msg_id, (name, (fields, columns)) in enumerate(topics.items()):
        spec = "uint64_t timestamp;" + "".join(f"{t}[{n}] {f};" if n else f"{t} {f};" for t, f, n in fields)
        fmt = ULog.MessageFormat(f"{name}:{spec}".encode(), None)
        ulog._message_formats[name] = fmt
        add = ULog._MessageAddLogged(struct.pack("<BH", 0, msg_id) + name.encode(), None, ulog._message_formats)
        table = np.zeros(len(columns["timestamp"]), dtype=add.dtype)
        for key, values in columns.items():
            table[key] = values
        add.buffer = bytearray(table.tobytes())
        ulog._data_list.append(ULog.Data(add))
    ulog._initial_parameters = dict(params)
    for key, value in info.items():
        ulog._msg_info_dict[key] = value
        ulog._msg_info_dict_types[key] = f"char[{len(value)}]" if isinstance(value, str) else "uint32_t"
    for level, t_us, text in messages:
        ulog._logged_messages.append(_logged(level, t_us, text))
    return ulog


def _logged(level: int, t_us: int, text: str) -> ULog.MessageLogging:
    data = struct.pack("<BQ", ord(str(level)), t_us) + text.encode()
    return ULog.MessageLogging(data, type("H", (), {"msg_size": len(data)})())


#: CT of the simulated vehicle's rotors (its CA_ROTORn_CT), N
def hover_ulog(recording: Path, out: Path, ct_n: float, *, style: str = "new") -> dict[str, int]:
    """Write the bench ``recording`` of a simulated flight as a PX4 ULog at ``out``; return the count
    of each topic written. ``style`` "new": actuator_motors (normalised), vehicle_angular_velocity and
    hover_thrust_estimate (PX4 >= 1.13); "old": actuator_outputs in PWM us with PWM_MAIN_MIN/MAX, no
    angular-velocity topic and no hover thrust estimate (PX4 1.10-ish)."""
    rec = open_recording(recording)
    by = rec.by_topic(["/vehicle/state", "/vehicle/rotors", "/vehicle/mode"])
    t0 = by["/vehicle/state"].log_time_ns[0]

    def us(times: list[int]) -> np.ndarray:
        return (np.asarray(times, dtype=np.int64) - t0) // 1000 + 1_000_000

    state, rotors, mode = by["/vehicle/state"], by["/vehicle/rotors"], by["/vehicle/mode"]
    s = state.messages
    t_state = us(state.log_time_ns)
    topics: dict[str, tuple[Fields, dict[str, np.ndarray]]] = {}
    q = np.array([[m.q_wxyz.w, m.q_wxyz.x, m.q_wxyz.y, m.q_wxyz.z] for m in s])  # type: ignore[attr-defined]
    topics["vehicle_attitude"] = (
        [("uint64_t", "timestamp_sample", 0), ("float", "q", 4)],
        {"timestamp": t_state, "timestamp_sample": t_state, **{f"q[{i}]": q[:, i] for i in range(4)}},
    )
    pos = np.array([[m.pos_ned_m.x, m.pos_ned_m.y, m.pos_ned_m.z] for m in s])  # type: ignore[attr-defined]
    vel = np.array([[m.vel_ned_m_s.x, m.vel_ned_m_s.y, m.vel_ned_m_s.z] for m in s])  # type: ignore[attr-defined]
    topics["vehicle_local_position"] = (
        [("float", n, 0) for n in ("x", "y", "z", "vx", "vy", "vz")],
        {
            "timestamp": t_state,
            **{n: c for n, c in zip(("x", "y", "z", "vx", "vy", "vz"), [*pos.T, *vel.T], strict=True)},
        },
    )
    if style == "new":
        rates = np.array([[m.rates_body_rad_s.x, m.rates_body_rad_s.y, m.rates_body_rad_s.z] for m in s])  # type: ignore[attr-defined]
        topics["vehicle_angular_velocity"] = (
            [("uint64_t", "timestamp_sample", 0), ("float", "xyz", 3)],
            {"timestamp": t_state, "timestamp_sample": t_state, **{f"xyz[{i}]": rates[:, i] for i in range(3)}},
        )
    t_rot = us(rotors.log_time_ns)
    u = np.array([list(m.actuator_output) for m in rotors.messages])  # type: ignore[attr-defined]
    armed_rot = np.array([m.pwm_us[0] > 950 for m in rotors.messages])  # type: ignore[attr-defined]
    if style == "new":
        control = np.where(armed_rot[:, None], u, np.nan)
        topics["actuator_motors"] = (
            [("uint16_t", "reversible_flags", 0), ("float", "control", 12)],
            {"timestamp": t_rot, **{f"control[{i}]": control[:, i] for i in range(4)}},
        )
    else:
        pwm = np.where(armed_rot[:, None], 1000.0 + 1000.0 * u, 900.0)
        topics["actuator_outputs"] = (
            [("uint32_t", "noutputs", 0), ("float", "output", 16)],
            {"timestamp": t_rot, "noutputs": np.full(len(t_rot), 4), **{f"output[{i}]": pwm[:, i] for i in range(4)}},
        )
    t_mode = us(mode.log_time_ns)
    nav = {6: 14, 4: 0}  # OFFBOARD -> NAVIGATION_STATE_OFFBOARD; AUTO -> takeoff / land / loiter below
    auto = {2: 17, 3: 4, 6: 18}
    nav_state = [
        auto.get(m.px4_sub_mode, 4) if m.px4_main_mode == 4 else nav.get(m.px4_main_mode, 0)  # type: ignore[attr-defined]
        for m in mode.messages
    ]
    topics["vehicle_status"] = (
        [("uint8_t", "arming_state", 0), ("uint8_t", "nav_state", 0)],
        {
            "timestamp": t_mode,
            "arming_state": np.array([2 if m.armed else 1 for m in mode.messages]),  # type: ignore[attr-defined]
            "nav_state": np.array(nav_state),
        },
    )
    topics["vehicle_land_detected"] = (
        [("bool", "ground_contact", 0), ("bool", "maybe_landed", 0), ("bool", "landed", 0)],
        {"timestamp": t_mode, "landed": np.array([m.landed_state != 2 for m in mode.messages])},  # type: ignore[attr-defined]
    )
    if style == "new":  # PX4's HTE: the normalised collective that hovers, low-passed (tau 1.5 s), 10 Hz
        t_ctl = t_rot
        collective = (u**2).mean(axis=1)  # THR_MDL_FAC = 1: a motor's normalised thrust is u^2
        h, out_t, out_h = 0.5, [], []
        for k in range(len(t_ctl)):
            if armed_rot[k] and collective[k] > 0.05:
                h += (collective[k] - h) * 0.01 / 1.5
            if k % 10 == 0:
                out_t.append(t_ctl[k])
                out_h.append(h)
        topics["hover_thrust_estimate"] = (
            [
                ("uint64_t", "timestamp_sample", 0),
                ("float", "hover_thrust", 0),
                ("float", "hover_thrust_var", 0),
                ("bool", "valid", 0),
            ],
            {
                "timestamp": np.array(out_t),
                "hover_thrust": np.array(out_h),
                "hover_thrust_var": np.full(len(out_t), 1e-6),
                "valid": np.ones(len(out_t)),
            },
        )
    params: dict[str, float | int] = {f"CA_ROTOR{i}_CT": float(ct_n) for i in range(4)}
    params |= {"CA_ROTOR_COUNT": 4, "THR_MDL_FAC": 1.0, "MPC_USE_HTE": 1}
    if style == "old":
        params |= {"PWM_MAIN_MIN": 1000, "PWM_MAIN_MAX": 2000}
    ulog = build_ulog(
        topics,
        params,
        {"sys_name": "PX4", "ver_hw": "BENCH_SIM", "ver_sw_release": 0x010E0000},
        [(6, 1_000_000, "[logger] bench simulated flight")],
    )
    ulog.write_ulog(str(out))
    return {name: len(cols["timestamp"]) for name, (_f, cols) in topics.items()}
