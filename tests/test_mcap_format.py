"""The strut-kf MCAP run format, read by tools other than its Rust writer.

Every file the writer makes (written by `cargo run -p strut-io --example write_fixture`) is read
back by the Python `mcap` package with CRC validation, every message is parsed as strict JSON
(no NaN/Infinity) and validated against the jsonschema stored in the file, and the same files
are read by `@mcap/core` (the TypeScript reader Foxglove uses) through
`tools/mcap-ts-check/check.mjs`, which JSON.parses every message. The contract is
docs/mcap-schema.md.
"""

from __future__ import annotations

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
from mcap.stream_reader import StreamReader
from mcap.records import Channel, Message, Metadata, Schema

ROOT = Path(__file__).resolve().parent.parent
TS_CHECK = ROOT / "tools" / "mcap-ts-check"
FILES = ["run_zstd.mcap", "run_lz4.mcap", "run_none.mcap", "run_blocks.mcap", "legs.mcap", "nan.mcap"]
SCHEMA_OF_SUFFIX = {
    "accel": "strut_kf.AccelSample",
    "accel_block": "strut_kf.AccelBlock",
    "encoder": "strut_kf.EncoderSample",
    "reference": "strut_kf.ReferenceSample",
    "truth": "strut_kf.TruthSample",
    "estimate": "strut_kf.StrutEstimate",
    "estimate_block": "strut_kf.StrutEstimateBlock",
}


@pytest.fixture(scope="module")
def fixtures(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, dict[str, int]]]:
    """Writes the fixture files with the Rust writer; returns their folder and the manifest."""
    out = tmp_path_factory.mktemp("mcap")
    proc = subprocess.run(
        ["cargo", "run", "--quiet", "-p", "strut-io", "--example", "write_fixture", "--", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, f"write_fixture failed:\n{proc.stderr}"
    manifest: dict[str, dict[str, int]] = json.loads(proc.stdout)
    assert sorted(manifest) == sorted(FILES)
    return out, manifest


def _strict_json(data: bytes) -> Any:
    def no_constant(name: str) -> Any:
        raise ValueError(f"non-JSON constant {name} in a message")

    return json.loads(data.decode("utf-8"), parse_constant=no_constant)


def _read_all(path: Path) -> tuple[list[tuple[Schema, Channel, Message, Any]], list[Metadata]]:
    """Reads in log-time order through the summary and indexes, CRCs checked."""
    out = []
    with path.open("rb") as f:
        reader = make_reader(f, validate_crcs=True)
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            assert schema is not None
            out.append((schema, channel, message, _strict_json(message.data)))
        metadata = list(reader.iter_metadata())
    return out, metadata


@pytest.mark.parametrize("name", FILES)
def test_python_mcap_reads_every_message_with_crcs(fixtures: tuple[Path, dict[str, dict[str, int]]], name: str) -> None:
    folder, manifest = fixtures
    messages, _ = _read_all(folder / name)
    counts = Counter(channel.topic for _, channel, _, _ in messages)
    assert dict(counts) == manifest[name]
    validators: dict[int, jsonschema.protocols.Validator] = {}
    for schema, channel, message, body in messages:
        assert channel.message_encoding == "json"
        assert schema.encoding == "jsonschema"
        strut, suffix = channel.topic.strip("/").split("/")
        assert schema.name == SCHEMA_OF_SUFFIX[suffix], channel.topic
        if schema.id not in validators:
            schema_doc = json.loads(schema.data)
            jsonschema.Draft202012Validator.check_schema(schema_doc)
            validators[schema.id] = jsonschema.Draft202012Validator(schema_doc)
        errors = list(validators[schema.id].iter_errors(body))
        assert not errors, f"{channel.topic} seq {message.sequence}: {errors[0].message}"
        ts = body["timestamp"]
        assert ts["sec"] * 1_000_000_000 + ts["nsec"] == message.log_time
        assert message.publish_time == message.log_time  # simulated runs
        for value in body.values():
            if isinstance(value, float):
                assert math.isfinite(value)


@pytest.mark.parametrize("name", FILES)
def test_stream_reader_checks_every_record_crc(fixtures: tuple[Path, dict[str, dict[str, int]]], name: str) -> None:
    folder, manifest = fixtures
    counts: Counter[str] = Counter()
    channels: dict[int, Channel] = {}
    with (folder / name).open("rb") as f:
        for record in StreamReader(f, validate_crcs=True).records:
            if isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                counts[channels[record.channel_id].topic] += 1
    assert dict(counts) == manifest[name]


def test_run_metadata_record(fixtures: tuple[Path, dict[str, dict[str, int]]]) -> None:
    folder, _ = fixtures
    _, metadata = _read_all(folder / "run_zstd.mcap")
    run = {m.name: m.metadata for m in metadata}["strut_kf.run"]
    assert run["strut_kf.format_version"] == "1"
    assert run["strut_kf.struts"] == "strut"
    assert run["preset"] == "paper-300mm"
    _, metadata = _read_all(folder / "legs.mcap")
    by_name = {m.name: m.metadata for m in metadata}
    assert by_name["strut_kf.run"]["strut_kf.struts"] == "leg1,leg2,leg3,leg4,leg5,leg6"
    assert by_name["strut_kf.strut.leg3"]["seed"] == "3"


def test_block_file_marks_its_decimated_plot_topic(fixtures: tuple[Path, dict[str, dict[str, int]]]) -> None:
    folder, manifest = fixtures
    with (folder / "run_blocks.mcap").open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    by_topic = {c.topic: c for c in summary.channels.values()}
    assert by_topic["/strut/accel"].metadata == {
        "strut_kf.role": "decimated",
        "strut_kf.source": "/strut/accel_block",
        "strut_kf.decimation": "10",
    }
    assert by_topic["/strut/accel_block"].metadata == {}
    messages, _ = _read_all(folder / "run_blocks.mcap")
    blocks = [b for _, c, _, b in messages if c.topic == "/strut/accel_block"]
    samples = sum(len(b["accel_mps2"]) for b in blocks)
    assert samples == 600
    assert all(len(b["valid"]) == len(b["accel_mps2"]) == len(b["cross_y_mps2"]) for b in blocks)
    # The decimated copy holds every 10th sample of the blocks, bit for bit.
    flat = [(b["timestamp"]["sec"] * 10**9 + b["timestamp"]["nsec"] + i * b["period_ns"], v) for b in blocks for i, v in enumerate(b["accel_mps2"])]
    plot = [(p["timestamp"]["sec"] * 10**9 + p["timestamp"]["nsec"], p["accel_mps2"]) for _, c, _, p in messages if c.topic == "/strut/accel"]
    assert plot == flat[::10]
    assert manifest["run_blocks.mcap"]["/strut/accel"] == 60


def test_block_file_keeps_estimate_blocks_and_a_marked_decimated_estimate(fixtures: tuple[Path, dict[str, dict[str, int]]]) -> None:
    folder, manifest = fixtures
    with (folder / "run_blocks.mcap").open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    by_topic = {c.topic: c for c in summary.channels.values()}
    assert by_topic["/strut/estimate"].metadata == {
        "strut_kf.role": "decimated",
        "strut_kf.source": "/strut/estimate_block",
        "strut_kf.decimation": "4",
    }
    messages, _ = _read_all(folder / "run_blocks.mcap")
    blocks = [b for _, c, _, b in messages if c.topic == "/strut/estimate_block"]
    keys = ["position_m", "velocity_mps", "accel_bias_mps2", "sigma_position_m", "sigma_velocity_mps", "innovation_m", "nis", "flags"]
    for b in blocks:
        assert len({len(b[k]) for k in keys}) == 1
        assert all((i is None) == (n is None) for i, n in zip(b["innovation_m"], b["nis"]))
    flat = [
        (b["timestamp"]["sec"] * 10**9 + b["timestamp"]["nsec"] + i * b["period_ns"], {k: b[k][i] for k in keys})
        for b in blocks
        for i in range(len(b["position_m"]))
    ]
    assert len(flat) == 60
    assert any(e["innovation_m"] is None for _, e in flat) and any(e["flags"] for _, e in flat)
    # The decimated copy holds every 4th estimate of the blocks, bit for bit.
    plot = []
    for _, c, _, p in messages:
        if c.topic == "/strut/estimate":
            t = p.pop("timestamp")
            plot.append((t["sec"] * 10**9 + t["nsec"], p))
    expect = [(t, {k: v for k, v in e.items() if v is not None}) for t, e in flat[::4]]
    assert plot == expect
    assert manifest["run_blocks.mcap"]["/strut/estimate"] == 15


def test_nan_given_to_the_writer_is_invalid_zero(fixtures: tuple[Path, dict[str, dict[str, int]]]) -> None:
    folder, _ = fixtures
    messages, _ = _read_all(folder / "nan.mcap")
    accel = [b for _, c, _, b in messages if c.topic == "/strut/accel"]
    for i, body in enumerate(accel):
        if i % 4 in (1, 2):  # NaN, +inf
            assert body["valid"] is False and body["accel_mps2"] == 0.0
        else:
            assert body["valid"] is True and body["accel_mps2"] == i * 0.25
    encoder = [b for _, c, _, b in messages if c.topic == "/strut/encoder"]
    assert [b["valid"] for b in encoder].count(False) == 4
    assert all(b["position_m"] == 0.0 for b in encoder if not b["valid"])
    assert [b["count"] for b in encoder] == list(range(20))


def test_estimate_flags_are_string_arrays(fixtures: tuple[Path, dict[str, dict[str, int]]]) -> None:
    folder, _ = fixtures
    messages, _ = _read_all(folder / "run_zstd.mcap")
    est = [b for _, c, _, b in messages if c.topic == "/strut/estimate"]
    assert est and all(isinstance(b["flags"], list) for b in est)
    assert {f for b in est for f in b["flags"]} <= {"gated", "dropout", "invalid_input", "non_finite"}
    assert any("innovation_m" in b for b in est) and any("innovation_m" not in b for b in est)


@pytest.mark.parametrize("name", FILES)
def test_mcap_core_typescript_reader_parses_every_message(fixtures: tuple[Path, dict[str, dict[str, int]]], name: str) -> None:
    folder, manifest = fixtures
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed")
    if not (TS_CHECK / "node_modules" / "@mcap" / "core").is_dir():
        pytest.fail("run `npm ci --prefix tools/mcap-ts-check` first (scripts/test.sh does)")
    proc = subprocess.run([node, str(TS_CHECK / "check.mjs"), str(folder / name)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["topics"] == manifest[name]
    assert summary["messages"] == summary["indexed_messages"] == sum(manifest[name].values())
    for topic, schema in summary["schemas"].items():
        assert schema == SCHEMA_OF_SUFFIX[topic.strip("/").split("/")[1]]
