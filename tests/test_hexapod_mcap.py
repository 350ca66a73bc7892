"""A hexapod file (`docs/mcap-schema.md`, "Hexapod files") through the Python and TypeScript MCAP
readers: CRCs, every message JSON, Foxglove's messages valid against their schemas (jsonschema
here; ajv against `@foxglove/schemas` in `tools/mcap-ts-check`), the geometry in the metadata,
and the scene's ellipsoid consistent with the pose estimate's σ."""

from __future__ import annotations

import io
import json
import math
import shutil
import subprocess
from collections import Counter
from pathlib import Path
from typing import Any

import jsonschema
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from test_parity import strut

ROOT = Path(__file__).resolve().parent.parent
TS_CHECK = ROOT / "tools" / "mcap-ts-check"
GEOMETRY_KEYS = ["hexapod.base_m", "hexapod.platform_m", "hexapod.home_pose", "hexapod.home_length_m",
                 "hexapod.sensor_offset_m", "hexapod.tool_offset_m"]


@pytest.fixture(scope="module")
def fused(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("hexapod")
    strut("simulate", "--preset", "hexapod-gough", "--seed", "4", "-o", str(d / "cal.mcap"))
    strut("hexapod-calibrate", str(d / "cal.mcap"), "-o", str(d / "legs"), "--max-evaluations", "20")
    strut("fuse", str(d / "cal.mcap"), "--config", str(d / "legs"), "-o", str(d / "fused.mcap"))
    return d / "fused.mcap"


Read = tuple[list[tuple[Any, Any, Any, Any]], dict[str, dict[str, str]]]


@pytest.fixture(scope="module")
def read(fused: Path) -> Read:
    """The fused file read once, in log-time order, CRCs checked."""
    return _read(fused)


def _read(path: Path) -> Read:
    out = []
    with path.open("rb") as f:
        reader = make_reader(f, validate_crcs=True)
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            out.append((schema, channel, message, json.loads(message.data)))
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return out, meta


def test_python_reader_sees_legs_foxglove_topics_and_geometry(read: Read) -> None:
    messages, meta = read
    counts = Counter(c.topic for _, c, _, _ in messages)
    for leg in range(1, 7):
        for suffix in ["accel", "encoder", "reference", "truth", "estimate"]:
            assert counts[f"/leg{leg}/{suffix}"] > 0
    schemas = {c.topic: s.name for s, c, _, _ in messages}
    assert schemas["/hexapod/pose"] == "foxglove.PoseInFrame"
    assert schemas["/tf"] == "foxglove.FrameTransforms"
    assert schemas["/hexapod/scene"] == "foxglove.SceneUpdate"
    assert schemas["/hexapod/pose_estimate"] == "strut_kf.HexapodEstimate"
    run = meta["strut_kf.run"]
    assert run["strut_kf.struts"] == "leg1,leg2,leg3,leg4,leg5,leg6"
    for k in GEOMETRY_KEYS:
        assert k in run
    assert len(run["hexapod.base_m"].split(",")) == 18
    # Every message carries its log time; every Foxglove message validates (a sample of each
    # topic, every scene).
    validators: dict[str, Any] = {}
    seen: Counter[str] = Counter()
    for schema, channel, message, body in messages:
        ts = body.get("timestamp") or (body.get("transforms") or [{}])[0].get("timestamp") \
            or (body.get("entities") or [{}])[0].get("timestamp")
        assert ts["sec"] * 1_000_000_000 + ts["nsec"] == message.log_time, channel.topic
        if not channel.topic.startswith(("/hexapod", "/tf")):
            continue
        seen[channel.topic] += 1
        if channel.topic != "/hexapod/scene" and seen[channel.topic] % 97 != 1:
            continue
        v = validators.setdefault(schema.name, jsonschema.Draft202012Validator(json.loads(schema.data)))
        v.validate(body)
    assert seen["/hexapod/scene"] > 100


def test_scene_draws_six_legs_and_the_magnified_two_sigma_ellipsoid(read: Read) -> None:
    messages, _ = read
    estimates = {m.log_time: b for _, c, m, b in messages if c.topic == "/hexapod/pose_estimate"}
    scenes = [(m.log_time, b) for _, c, m, b in messages if c.topic == "/hexapod/scene"]
    checked = 0
    for t, scene in scenes[10::37]:
        (entity,) = scene["entities"]
        meta = {kv["key"]: kv["value"] for kv in entity["metadata"]}
        mag = float(meta["ellipsoid_magnification"])
        assert mag == 1000.0
        legs = next(line for line in entity["lines"] if line["type"] == 2)
        assert len(legs["points"]) == 12
        (sphere,) = entity["spheres"]
        # Diameters 2·2σ along the principal axes: Σ (size/4/mag)² is the covariance's trace.
        trace = sum((sphere["size"][a] / 4.0 / mag) ** 2 for a in "xyz")
        sig = estimates[t]["tool_sigma_m"]
        assert math.isclose(trace, sum(sig[a] ** 2 for a in "xyz"), rel_tol=1e-9)
        tool = estimates[t]["tool_position_m"]
        assert all(math.isclose(sphere["pose"]["position"][a], tool[a], abs_tol=1e-12) for a in "xyz")
        checked += 1
    assert checked > 10


def _node() -> str:
    node = shutil.which("node")
    if node is None:
        pytest.fail("node is not installed (scripts/test.sh installs the TypeScript check)")
    if not (TS_CHECK / "node_modules" / "@foxglove" / "schemas").is_dir():
        pytest.fail("run `npm ci --prefix tools/mcap-ts-check` first (scripts/test.sh does)")
    return node


def test_typescript_reader_validates_foxglove_messages(fused: Path) -> None:
    proc = subprocess.run([_node(), str(TS_CHECK / "check.mjs"), str(fused)], capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["messages"] == summary["indexed_messages"]
    fox = sum(n for t, n in summary["topics"].items() if summary["schemas"][t].startswith("foxglove."))
    assert summary["foxglove_messages"] == fox > 0


def test_typescript_check_rejects_a_scene_without_lines(fused: Path, read: Read, tmp_path: Path) -> None:
    with fused.open("rb") as f:
        reader = make_reader(f)
        schema = next(s for s in reader.get_summary().schemas.values() if s.name == "foxglove.SceneUpdate")
    good = next(b for _, c, _, b in read[0] if c.topic == "/hexapod/scene")
    bad = json.loads(json.dumps(good))
    del bad["entities"][0]["lines"]
    buf = io.BytesIO()
    w = Writer(buf)
    w.start()
    sid = w.register_schema(name=schema.name, encoding=schema.encoding, data=schema.data)
    cid = w.register_channel(topic="/hexapod/scene", message_encoding="json", schema_id=sid)
    ts = good["entities"][0]["timestamp"]
    t = ts["sec"] * 1_000_000_000 + ts["nsec"]
    w.add_message(channel_id=cid, log_time=t, publish_time=t, data=json.dumps(bad).encode())
    w.finish()
    path = tmp_path / "bad_scene.mcap"
    path.write_bytes(buf.getvalue())
    proc = subprocess.run([_node(), str(TS_CHECK / "check.mjs"), str(path)], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 1
    assert "not a valid foxglove.SceneUpdate" in proc.stderr, proc.stderr
