#!/usr/bin/env python3
"""Writes the ROS 2 test bags of strut-io with two independent writers of the format.

    .venv/bin/python tools/ros2_fixtures/generate.py [OUT_DIR]
    .venv/bin/python tools/ros2_fixtures/generate.py --long SECONDS OUT.mcap

The second form writes one long bag like imu_joint.mcap (1 kHz /imu, 100 Hz /joint_states, no
laser), not committed, for measuring the reader's memory on a long recording (docs/ros2.md).

OUT_DIR defaults to crates/strut-io/tests/data/ros2/. The files (a few kB each):

- imu_joint.mcap        mcap-ros2-support: /imu (sensor_msgs/msg/Imu, 1 kHz), /joint_states
                        (sensor_msgs/msg/JointState, joints "base" and "strut1", 250 Hz; every
                        5th message carries only "base", as a second publisher would), /laser
                        (std_msgs/msg/Float64, 100 Hz, metres). Header stamps are the sensor
                        times; log_time is 2 ms later (the recorder's receive time).
- odd.mcap              mcap-ros2-support: as imu_joint.mcap but shorter, with two Imu header
                        stamps that go backwards (log_time stays monotonic) and one NaN sample.
- static.mcap          mcap-ros2-support: the strut at rest for 0.3 s (IMU x: bias 0.02 m/s^2 plus
                        white noise; joint strut1 constant), for `allan` and `calibrate`.
- bad_schema.mcap       mcap-ros2-support: /imu registered as sensor_msgs/msg/Imu with a
                        definition that lacks linear_acceleration_covariance.
- rosbags_bag/          rosbags (a `ros2 bag record`-style directory: metadata.yaml + one
                        .mcap): /imu, /strut/position (std_msgs/msg/Float64MultiArray, element 1
                        is the strut in mm), /joint_states.
- split_bag/            two mcap-ros2-support files holding the two halves of one recording and
                        a metadata.yaml listing them (written here, in rosbag2's layout).
- expected.json         the values written, for the Rust tests to compare against.

It also writes the seeds of the `ros2_cdr` fuzz target (fuzz/seeds/ros2_cdr/): one message of each
type read back from the files above with the `mcap` package, behind the target's selector byte.

The motion: the strut extends p(t) = A sin(2 pi f t), A = 5 mm, f = 2 Hz; the IMU's x axis points
along the strut, so linear_acceleration.x = p''(t) + noise, y = small cross-axis noise,
z = 9.80665 m/s^2 (gravity, the IMU's z points up). Deterministic (fixed seed).
"""

from __future__ import annotations

import json
import math
import random
import shutil
import sys
from pathlib import Path

from mcap_ros2.writer import Writer as Ros2Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as BagWriter
from rosbags.typesys import Stores, get_typestore

T0_S = 1_700_000_000  # header stamps start here (s since the epoch)
LOG_DELAY_NS = 2_000_000  # log_time = stamp + 2 ms
AMPLITUDE_M = 5e-3
FREQ_HZ = 2.0
G = 9.80665

# The definitions as `ros2 bag record` stores them (rclcpp writes the .msg text with its
# dependencies; comments trimmed).
HEADER_DEPS = """================================================================================
MSG: std_msgs/Header
# Standard metadata for higher-level stamped data types.
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
# Time indicates a specific point in time, relative to a clock's 0 point.
int32 sec
uint32 nanosec
"""
IMU_DEF = (
    """# This is a message to hold data from an IMU (Inertial Measurement Unit)
std_msgs/Header header

geometry_msgs/Quaternion orientation
float64[9] orientation_covariance # Row major about x, y, z axes

geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance # Row major about x, y, z axes

geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance # Row major x, y z
"""
    + HEADER_DEPS
    + """================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
"""
)
BAD_IMU_DEF = IMU_DEF.replace(
    "float64[9] linear_acceleration_covariance # Row major x, y z\n", ""
)
JOINT_STATE_DEF = (
    """std_msgs/Header header

string[] name
float64[] position
float64[] velocity
float64[] effort
"""
    + HEADER_DEPS
)
FLOAT64_DEF = "float64 data\n"


def position_m(t: float) -> float:
    return AMPLITUDE_M * math.sin(2 * math.pi * FREQ_HZ * t)


def accel_mps2(t: float) -> float:
    w = 2 * math.pi * FREQ_HZ
    return -AMPLITUDE_M * w * w * math.sin(w * t)


def stamp(t_ns: int) -> dict:
    return {"sec": t_ns // 1_000_000_000, "nanosec": t_ns % 1_000_000_000}


def imu_msg(t_ns: int, ax: float, ay: float, az: float) -> dict:
    return {
        "header": {"stamp": stamp(t_ns), "frame_id": "strut_imu"},
        "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
        "orientation_covariance": [-1.0] + [0.0] * 8,
        "angular_velocity": {"x": 0.0, "y": 0.0, "z": 0.0},
        "angular_velocity_covariance": [0.0] * 9,
        "linear_acceleration": {"x": ax, "y": ay, "z": az},
        "linear_acceleration_covariance": [0.09, 0, 0, 0, 0.09, 0, 0, 0, 0.09],
    }


def joint_msg(t_ns: int, names: list[str], pos: list[float]) -> dict:
    return {
        "header": {"stamp": stamp(t_ns), "frame_id": ""},
        "name": names,
        "position": pos,
        "velocity": [0.0] * len(pos),
        "effort": [],
    }


def motion(rng: random.Random, duration_s: float, imu_hz: float, joint_hz: float, laser_hz: float):
    """Samples of the motion: (stamp_ns, ax, ay, az), (stamp_ns, names, positions), (stamp_ns, m)."""
    t0 = T0_S * 1_000_000_000
    imu = []
    for i in range(round(duration_s * imu_hz)):
        t = i / imu_hz
        imu.append(
            (
                t0 + round(t * 1e9),
                accel_mps2(t) + rng.gauss(0.0, 0.05),
                rng.gauss(0.0, 0.01),
                G + rng.gauss(0.0, 0.01),
            )
        )
    joints = []
    for i in range(round(duration_s * joint_hz)):
        t = i / joint_hz
        # Quantised as a 3.33 um encoder reports it.
        p = round(position_m(t) / (5e-3 / 1500)) * (5e-3 / 1500)
        if i % 5 == 4:
            joints.append((t0 + round(t * 1e9), ["base"], [0.25]))
        else:
            joints.append((t0 + round(t * 1e9), ["base", "strut1"], [0.25, p]))
    laser = []
    for i in range(round(duration_s * laser_hz)):
        t = i / laser_hz
        laser.append((t0 + round(t * 1e9), position_m(t)))
    return imu, joints, laser


def write_ros2_mcap(path: Path, imu, joints, laser, imu_def=IMU_DEF, log_times=None) -> None:
    """Writes one file with mcap-ros2-support, messages in log_time order."""
    with path.open("wb") as f:
        # Small chunks, as a long recording has many: a cut file keeps its first chunks.
        w = Ros2Writer(f, chunk_size=4096)
        s_imu = w.register_msgdef("sensor_msgs/msg/Imu", imu_def)
        s_js = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_DEF)
        s_f = w.register_msgdef("std_msgs/msg/Float64", FLOAT64_DEF)
        events = []
        for k, (t, ax, ay, az) in enumerate(imu):
            lt = log_times[k] if log_times else t + LOG_DELAY_NS
            events.append((lt, 0, "/imu", s_imu, imu_msg(t, ax, ay, az)))
        for t, names, pos in joints:
            events.append((t + LOG_DELAY_NS, 1, "/joint_states", s_js, joint_msg(t, names, pos)))
        for t, m in laser:
            events.append((t + LOG_DELAY_NS, 2, "/laser", s_f, {"data": m}))
        events.sort(key=lambda e: (e[0], e[1]))
        seq = {}
        for lt, _, topic, schema, msg in events:
            seq[topic] = seq.get(topic, 0) + 1
            w.write_message(topic, schema, msg, log_time=lt, publish_time=lt, sequence=seq[topic])
        w.finish()


def write_rosbags_bag(path: Path, imu, joints) -> None:
    """A bag directory written by rosbags (metadata.yaml + .mcap)."""
    ts = get_typestore(Stores.ROS2_HUMBLE)
    Imu = ts.types["sensor_msgs/msg/Imu"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    Quaternion = ts.types["geometry_msgs/msg/Quaternion"]
    Vector3 = ts.types["geometry_msgs/msg/Vector3"]
    JointState = ts.types["sensor_msgs/msg/JointState"]
    F64MA = ts.types["std_msgs/msg/Float64MultiArray"]
    Layout = ts.types["std_msgs/msg/MultiArrayLayout"]
    Dim = ts.types["std_msgs/msg/MultiArrayDimension"]
    import numpy as np

    def header(t_ns: int, frame: str):
        return Header(stamp=Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000), frame_id=frame)

    with BagWriter(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c_imu = w.add_connection("/imu", Imu.__msgtype__, typestore=ts)
        c_pos = w.add_connection("/strut/position", F64MA.__msgtype__, typestore=ts)
        c_js = w.add_connection("/joint_states", JointState.__msgtype__, typestore=ts)
        events = []
        for t, ax, ay, az in imu:
            m = Imu(
                header=header(t, "strut_imu"),
                orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
                orientation_covariance=np.zeros(9),
                angular_velocity=Vector3(x=0.0, y=0.0, z=0.0),
                angular_velocity_covariance=np.zeros(9),
                linear_acceleration=Vector3(x=ax, y=ay, z=az),
                linear_acceleration_covariance=np.zeros(9),
            )
            events.append((t + LOG_DELAY_NS, c_imu, ts.serialize_cdr(m, Imu.__msgtype__)))
        for t, names, pos in joints:
            if len(names) < 2:
                continue
            # The strut in mm as element 1 (element 0: a spare channel of the DAQ).
            arr = F64MA(
                layout=Layout(dim=[Dim(label="channel", size=2, stride=2)], data_offset=0),
                data=np.array([-1.0, pos[1] * 1e3]),
            )
            events.append((t + LOG_DELAY_NS, c_pos, ts.serialize_cdr(arr, F64MA.__msgtype__)))
            js = JointState(
                header=header(t, ""),
                name=list(names),
                position=np.array(pos),
                velocity=np.zeros(len(pos)),
                effort=np.zeros(0),
            )
            events.append((t + LOG_DELAY_NS, c_js, ts.serialize_cdr(js, JointState.__msgtype__)))
        events.sort(key=lambda e: e[0])
        for lt, conn, data in events:
            w.write(conn, lt, data)


def write_split_bag(path: Path, imu, joints, laser) -> None:
    """Two files of one recording, split in time, with a metadata.yaml that lists them."""
    path.mkdir()
    half_ns = imu[len(imu) // 2][0]
    names = []
    for k, part in enumerate(
        [
            (
                [x for x in imu if x[0] < half_ns],
                [x for x in joints if x[0] < half_ns],
                [x for x in laser if x[0] < half_ns],
            ),
            (
                [x for x in imu if x[0] >= half_ns],
                [x for x in joints if x[0] >= half_ns],
                [x for x in laser if x[0] >= half_ns],
            ),
        ]
    ):
        name = f"split_bag_{k}.mcap"
        write_ros2_mcap(path / name, *part)
        names.append(name)
    files = "\n".join(f"    - {n}" for n in names)
    (path / "metadata.yaml").write_text(
        f"""rosbag2_bagfile_information:
  version: 5
  storage_identifier: mcap
  duration:
    nanoseconds: {imu[-1][0] - imu[0][0]}
  starting_time:
    nanoseconds_since_epoch: {imu[0][0]}
  message_count: {len(imu) + len(joints) + len(laser)}
  topics_with_message_count: []
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
{files}
  files: []
"""
    )


def main() -> None:
    root = Path(__file__).resolve().parents[2]
    if len(sys.argv) == 4 and sys.argv[1] == "--long":
        imu, joints, laser = motion(random.Random(18), float(sys.argv[2]), 1000.0, 100.0, 0.0)
        write_ros2_mcap(Path(sys.argv[3]), imu, joints, laser)
        print(f"{sys.argv[3]}: {len(imu)} Imu, {len(joints)} JointState messages")
        return
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else root / "crates/strut-io/tests/data/ros2"
    out.mkdir(parents=True, exist_ok=True)
    for d in ["rosbags_bag", "split_bag"]:
        if (out / d).exists():
            shutil.rmtree(out / d)
    rng = random.Random(18)

    imu, joints, laser = motion(rng, 0.2, 1000.0, 250.0, 100.0)
    write_ros2_mcap(out / "imu_joint.mcap", imu, joints, laser)

    odd_imu, odd_joints, odd_laser = motion(rng, 0.05, 1000.0, 250.0, 100.0)
    odd_imu = [list(x) for x in odd_imu]
    # Stamps 10 and 30 go back 3 ms (a sensor clock step); log_time stays monotonic.
    log_times = [x[0] + LOG_DELAY_NS for x in odd_imu]
    for k in (10, 30):
        odd_imu[k][0] -= 3_000_000
    odd_imu[20][1] = float("nan")
    odd_imu = [tuple(x) for x in odd_imu]
    write_ros2_mcap(out / "odd.mcap", odd_imu, odd_joints, odd_laser, log_times=log_times)

    t_start = T0_S * 1_000_000_000
    rest_imu = [
        (t_start + i * 1_000_000, 0.02 + rng.gauss(0.0, 0.05), rng.gauss(0.0, 0.01), G)
        for i in range(300)
    ]
    rest_joints = [(t_start + i * 10_000_000, ["strut1"], [0.1]) for i in range(30)]
    write_ros2_mcap(out / "static.mcap", rest_imu, rest_joints, [])

    write_ros2_mcap(out / "bad_schema.mcap", imu[:5], joints[:2], laser[:1], imu_def=BAD_IMU_DEF)

    bag_imu, bag_joints, _ = motion(rng, 0.1, 500.0, 100.0, 10.0)
    write_rosbags_bag(out / "rosbags_bag", bag_imu, bag_joints)

    write_split_bag(out / "split_bag", imu, joints, laser)

    def t_rel(xs, t0):
        return [x[0] - t0 for x in xs]

    t0 = imu[0][0]
    bt0 = bag_imu[0][0]
    expected = {
        "note": "written by tools/ros2_fixtures/generate.py; times in ns from the first stamp",
        "time_origin_ns": t0,
        "log_delay_ns": LOG_DELAY_NS,
        "imu_joint": {
            "accel_t_ns": t_rel(imu, t0),
            "accel_x_mps2": [x[1] for x in imu],
            "accel_y_mps2": [x[2] for x in imu],
            "accel_z_mps2": [x[3] for x in imu],
            "encoder_t_ns": [j[0] - t0 for j in joints if len(j[1]) == 2],
            "encoder_m": [j[2][1] for j in joints if len(j[1]) == 2],
            "joint_messages_without_strut1": sum(1 for j in joints if len(j[1]) < 2),
            "laser_t_ns": t_rel(laser, t0),
            "laser_m": [x[1] for x in laser],
        },
        "odd": {
            "accel_messages": len(odd_imu),
            "backwards": 2,
            "nan": 1,
        },
        "rosbags_bag": {
            "time_origin_ns": bt0,
            "accel_x_mps2": [x[1] for x in bag_imu],
            "encoder_t_ns": [j[0] - bt0 for j in bag_joints if len(j[1]) == 2],
            "encoder_m": [j[2][1] for j in bag_joints if len(j[1]) == 2],
        },
    }
    (out / "expected.json").write_text(json.dumps(expected, indent=1) + "\n")
    for p in sorted(out.rglob("*")):
        if p.is_file():
            print(f"{p.relative_to(out)}: {p.stat().st_size} bytes")
    write_fuzz_seeds(out, root / "fuzz/seeds/ros2_cdr")


def write_fuzz_seeds(data: Path, seeds: Path) -> None:
    """One CDR payload of each type, prefixed by the ros2_cdr target's selector byte."""
    from mcap.reader import make_reader

    seeds.mkdir(parents=True, exist_ok=True)
    selector = {
        "sensor_msgs/msg/Imu": 0,
        "sensor_msgs/msg/JointState": 1,
        "std_msgs/msg/Float64": 2,
        "std_msgs/msg/Float64MultiArray": 3,
    }
    found = {}
    for f in [data / "imu_joint.mcap", data / "rosbags_bag/rosbags_bag.mcap"]:
        with f.open("rb") as fh:
            for schema, _channel, message in make_reader(fh).iter_messages():
                if schema is not None and schema.name not in found:
                    found[schema.name] = message.data
    for name, payload in sorted(found.items()):
        short = name.rsplit("/", 1)[-1].lower()
        (seeds / short).write_bytes(bytes([selector[name]]) + payload)
        # The same type with the schema-check bit, its definition as the payload.
        print(f"seed {short}: {len(payload) + 1} bytes")
    (seeds / "imu_definition").write_bytes(bytes([4]) + IMU_DEF.encode())


if __name__ == "__main__":
    main()
