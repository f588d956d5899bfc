"""Independent readers read our files: the mcap package alone, and @mcap/core under Node.js.

Neither uses any Scalewatch code: the expectations come from the Pass that was written and
from docs/recording-format.md (topics, encodings, base64 little-endian float32 blocks, the
1 kHz preview of calibrated kN).
"""

from __future__ import annotations

import base64
import json
import shutil
import subprocess
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader

from detector.recording import Pass, write_pass
from tests.test_recording import make_pass

ROOT = Path(__file__).resolve().parents[1]
NODE_PROJECT = ROOT / "tests" / "node"
N_SAMPLES, BLOCK = 2_500, 1_000

UNIT_KN = {"N": 1e-3, "kN": 1.0, "MN": 1e3, "lbf": 4.4482216152605e-3}


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> tuple[Pass, Path]:
    p = make_pass(n=N_SAMPLES)
    path = tmp_path_factory.mktemp("readers") / "pass.mcap"
    write_pass(p, path, block_samples=BLOCK)
    return p, path


def expected_counts(p: Pass) -> dict[str, int]:
    blocks = -(-N_SAMPLES // BLOCK)
    counts = {s.topic: blocks for s in p.sensors}
    counts.update({"/pass": 1, "/station": 1, "/truth": 1, "/preview/pad_load": N_SAMPLES // 10})
    counts.update({"/detector/assessment": 1, "/detector/speed": 1})
    return counts


def expected_preview_kn(p: Pass, window: int = 0) -> dict[str, float]:
    """First preview values from the stored samples and the calibration, computed here."""
    values = {}
    for row, sensor in enumerate(p.sensors):
        entry = next(
            c for c in p.layout.calibration if (c.sleeper, c.rail) == (sensor.sleeper, sensor.rail)
        )
        stored = p.samples[row, 10 * window : 10 * window + 10].astype(np.float64)
        kn = (entry.gain * stored.mean() + entry.offset) * UNIT_KN[sensor.unit]
        values[f"sleeper_{sensor.sleeper}_{sensor.rail}_kn"] = kn
    return values


def test_the_mcap_package_alone_reads_our_file(written: tuple[Pass, Path]) -> None:
    p, path = written
    with path.open("rb") as stream:
        reader = make_reader(stream, validate_crcs=True)
        assert reader.get_header().profile == "scalewatch-pass"
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        channels = {c.topic: c for c in summary.channels.values()}
        assert set(channels) == set(expected_counts(p))
        for channel in channels.values():
            assert channel.message_encoding == "json"
            assert summary.schemas[channel.schema_id].encoding == "jsonschema"
        block_schema = json.loads(summary.schemas[channels["/pad_load/4/left"].schema_id].data)
        assert block_schema["properties"]["samples"]["contentEncoding"] == "base64"
        meta = channels["/pad_load/5/right"].metadata
        assert meta == {"unit": "lbf", "sample_rate_hz": "10000.0", "position_m": "12.604"}
        assert [m.metadata for m in reader.iter_metadata()] == [{"version": "1"}]

        counts: Counter[str] = Counter()
        blocks: dict[str, list[tuple[int, bytes]]] = {}
        previews: list[tuple[int, dict[str, Any]]] = []
        records: dict[str, Any] = {}
        for _, channel, message in reader.iter_messages():
            counts[channel.topic] += 1
            decoded = json.loads(message.data)
            if channel.topic.startswith("/pad_load/"):
                raw = base64.b64decode(decoded["samples"])
                blocks.setdefault(channel.topic, []).append((message.log_time, raw))
            elif channel.topic == "/preview/pad_load":
                previews.append((message.log_time, decoded))
            else:
                records[channel.topic] = decoded
    assert dict(counts) == expected_counts(p)
    by_topic = {c.topic: c.id for c in summary.channels.values()}
    stats = summary.statistics.channel_message_counts
    assert {t: stats[i] for t, i in by_topic.items()} == expected_counts(p)

    for row, sensor in enumerate(p.sensors):
        times = [t for t, _ in blocks[sensor.topic]]
        assert times == [p.start_time_ns + k * BLOCK * 100_000 for k in range(3)]
        stored = np.frombuffer(b"".join(raw for _, raw in blocks[sensor.topic]), dtype="<f4")
        assert stored.tobytes() == p.samples[row].tobytes()
    assert [t for t, _ in previews[:2]] == [p.start_time_ns + 450_000, p.start_time_ns + 1_450_000]
    for window in (1, 2, N_SAMPLES // 10 - 1):  # (window 0 holds ±float32 max: not plot data)
        expected = expected_preview_kn(p, window)
        assert set(previews[window][1]) == set(expected)
        for key, value in expected.items():
            assert previews[window][1][key] == pytest.approx(value, abs=6e-4, rel=1e-9)
    assert records["/pass"]["station_id"] == "LT-VLN-017"
    assert records["/station"]["sleepers"] == [4, 5, 6]
    assert records["/truth"]["wheels"][0]["height_mm"] == 1.2
    assert records["/detector/assessment"]["height_mm"] == 1.19


def node_reader() -> list[str]:
    node = shutil.which("node")
    if node is None:
        pytest.skip("Node.js is not installed (`node` is not on PATH); .ci/run installs it")
    if not (NODE_PROJECT / "node_modules" / "@mcap" / "core").is_dir():
        pytest.skip(
            "tests/node/node_modules is missing: run `npm ci --prefix tests/node` (.ci/run does)"
        )
    return [node, str(NODE_PROJECT / "read_mcap.mjs")]


def test_the_typescript_reader_reads_our_file(written: tuple[Pass, Path]) -> None:
    p, path = written
    command = node_reader()
    proc = subprocess.run(
        [*command, str(path)], capture_output=True, text=True, timeout=120, cwd=NODE_PROJECT
    )
    assert proc.returncode == 0, proc.stderr
    found = json.loads(proc.stdout)
    assert found["profile"] == "scalewatch-pass"
    topics = {c["topic"]: c for c in found["channels"]}
    assert set(topics) == set(expected_counts(p))
    assert {c["messageEncoding"] for c in found["channels"]} == {"json"}
    assert {c["schemaEncoding"] for c in found["channels"]} == {"jsonschema"}
    assert topics["/pad_load/4/right"]["metadata"]["unit"] == "N"
    assert topics["/pad_load/4/left"]["schema"]["properties"]["samples"]["contentEncoding"] == (
        "base64"
    )
    assert found["counts"] == expected_counts(p)
    assert {k: int(v) for k, v in found["statistics"]["channelMessageCounts"].items()} == (
        expected_counts(p)
    )
    assert found["metadata"] == {"scalewatch-pass": {"version": "1"}}
    assert found["pass"]["station_id"] == "LT-VLN-017"
    assert found["inLogTimeOrder"] is True
    for row, sensor in enumerate(p.sensors):
        block = found["firstBlocks"][sensor.topic]
        assert int(block["logTime"]) == p.start_time_ns
        assert block["count"] == BLOCK
        assert block["values"] == [float(v) for v in p.samples[row, :8]]
    previews = found["previews"]
    assert [int(m["logTime"]) for m in previews] == [
        p.start_time_ns + 450_000 + k * 10**6 for k in range(3)
    ]
    for key, value in expected_preview_kn(p, window=1).items():
        assert previews[1]["data"][key] == pytest.approx(value, abs=6e-4, rel=1e-9)
