"""ROS 2 bags through ``read_run`` and ``fuse_file``: the mapping as keyword arguments, as the
CLI's flags give it, against the committed fixtures of ``tools/ros2_fixtures/generate.py``
(written by the Python ``mcap-ros2-support`` and ``rosbags`` packages) and the values the
generator recorded in ``expected.json``."""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any, Callable, TypeVar

import numpy as np
import pytest
from mcap.reader import make_reader

import strut_kf

DATA = Path(__file__).resolve().parents[1] / "crates/strut-io/tests/data/ros2"
EXPECTED: dict[str, Any] = json.loads((DATA / "expected.json").read_text())

# The flags of `strut fuse BAG --accel-topic /imu --accel-axis x --encoder-topic /joint_states
# --joint strut1 --reference-topic /laser`.
T = TypeVar("T")


def noted(f: Callable[..., T], *args: Any, **kwargs: Any) -> tuple[T, list[str]]:
    """``f(*args, **kwargs)`` and the warnings it issued (a bag's reading notes)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = f(*args, **kwargs)
    return out, [str(w.message) for w in caught]


def read(*args: Any, **kwargs: Any) -> strut_kf.Run:
    """``read_run`` of imu_joint.mcap-like bags: the note of the second publisher's
    messages without the joint (every 5th /joint_states message carries only "base")."""
    run, notes = noted(strut_kf.read_run, *args, **kwargs)
    assert any("did not carry the joint" in n for n in notes), notes
    return run


MAPPING: dict[str, Any] = {
    "accel_topic": "/imu",
    "accel_axis": "x",
    "encoder_topic": "/joint_states",
    "joint": "strut1",
    "reference_topic": "/laser",
}


def test_read_run_reads_a_bag_with_the_mapping_as_keywords() -> None:
    run = read(DATA / "imu_joint.mcap", **MAPPING)
    x = EXPECTED["imu_joint"]
    assert run.accel_t_ns.tolist() == x["accel_t_ns"]
    # Bit for bit: CDR carries the float64 the writer was given.
    assert run.accel_mps2.tolist() == x["accel_x_mps2"]
    assert run.encoder_t_ns.tolist() == x["encoder_t_ns"]
    assert run.encoder_position_m.tolist() == x["encoder_m"]
    assert run.reference_position_m is not None and len(run.reference_position_m) > 0
    assert run.metadata["ros2.accel_topic"] == "/imu"
    assert run.metadata["ros2.encoder_joint"] == "strut1"


def test_the_axis_scale_and_a_mapping_file_as_the_cli_takes_them(tmp_path: Path) -> None:
    base = read(DATA / "imu_joint.mcap", **MAPPING)
    flipped = read(
        DATA / "imu_joint.mcap", **{**MAPPING, "accel_axis": "-x", "encoder_scale": 1e-3}
    )
    assert np.array_equal(flipped.accel_mps2, -base.accel_mps2)
    assert np.allclose(flipped.encoder_position_m, 1e-3 * base.encoder_position_m)
    m = tmp_path / "map.json"
    m.write_text(
        json.dumps(
            {
                "accel": {"topic": "/imu", "axis": "x"},
                "encoder": {"topic": "/joint_states", "joint": "strut1"},
                "reference": {"topic": "/laser"},
            }
        )
    )
    from_file = read(DATA / "imu_joint.mcap", ros2_map=m)
    assert np.array_equal(from_file.accel_mps2, base.accel_mps2)
    # Keywords override the file's fields, as flags do.
    over = read(DATA / "imu_joint.mcap", ros2_map=m, accel_axis="-x")
    assert np.array_equal(over.accel_mps2, -base.accel_mps2)


def test_a_bag_directory_is_one_run() -> None:
    whole = read(DATA / "imu_joint.mcap", **MAPPING)
    split = read(DATA / "split_bag", **MAPPING)
    assert np.array_equal(split.accel_t_ns, whole.accel_t_ns)
    assert np.array_equal(split.accel_mps2, whole.accel_mps2)


def out_of_order_estimates(path: Path) -> int:
    """The estimates of a fused file flagged ``out_of_order`` (read with the ``mcap``
    package)."""
    with path.open("rb") as f:
        return sum(
            "out_of_order" in json.loads(m.data)["flags"]
            for _, c, m in make_reader(f).iter_messages()
            if c.topic == "/strut/estimate"
        )


def test_fuse_file_fuses_a_bag_and_counts_backwards_stamps(tmp_path: Path) -> None:
    backwards = EXPECTED["odd"]["backwards"]
    out = tmp_path / "fused.mcap"
    rep, notes = noted(strut_kf.fuse_file, DATA / "odd.mcap", out, config="paper", **MAPPING)
    assert any(f"{backwards} accelerometer samples dropped" in n for n in notes), notes
    # On the recorder's clock nothing goes back: the filter's own count.
    log, notes = noted(
        strut_kf.fuse_file,
        DATA / "odd.mcap",
        tmp_path / "log.mcap",
        config="paper",
        stamp="log_time",
        **MAPPING,
    )
    assert not any("went backwards" in n for n in notes), notes
    assert rep["counters"]["out_of_order"] == log["counters"]["out_of_order"] + backwards
    assert rep["samples"]["accel"] == EXPECTED["odd"]["accel_messages"] - backwards
    # Each dropped sample flags the next estimate, as the core flags an out-of-order sample.
    assert out_of_order_estimates(out) == backwards
    assert out_of_order_estimates(tmp_path / "log.mcap") == 0
    fused = strut_kf.read_run(out)
    assert len(fused.accel_t_ns) == rep["samples"]["accel"]
    assert fused.metadata["ros2.accel_topic"] == "/imu"


def test_bad_mappings_raise_clear_errors(tmp_path: Path) -> None:
    bag = DATA / "imu_joint.mcap"
    with pytest.raises(strut_kf.InvalidParameterError, match="accel_axis"):
        strut_kf.read_run(bag, **{**MAPPING, "accel_axis": "w"})
    with pytest.raises(strut_kf.InvalidParameterError, match="stamp"):
        strut_kf.read_run(bag, **MAPPING, stamp="sensor")
    with pytest.raises(strut_kf.InvalidParameterError, match="strict"):
        strut_kf.read_run(bag, strict=True)
    with pytest.raises(strut_kf.RunFileError, match="base, strut1"):
        strut_kf.read_run(bag, **{**MAPPING, "joint": "strut7"})
    with pytest.raises(strut_kf.RunFileError, match="the decoder expects sensor_msgs/msg/Imu"):
        strut_kf.read_run(bag, **{**MAPPING, "accel_topic": "/joint_states"})
    with pytest.raises(strut_kf.RunFileError, match="went backwards"):
        strut_kf.read_run(DATA / "odd.mcap", **MAPPING, strict=True)
    # Without a mapping, a bag is not a strut run file: the error says how to map it.
    with pytest.raises(strut_kf.RunFileError, match="accel_topic|--accel-topic"):
        strut_kf.read_run(bag)
    # Nothing is written when the mapping is refused.
    out = tmp_path / "o.mcap"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(strut_kf.RunFileError):
            strut_kf.fuse_file(bag, out, config="paper", **{**MAPPING, "joint": "strut7"})
    assert not out.exists()
