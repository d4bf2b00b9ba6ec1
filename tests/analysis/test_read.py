"""The analysis reader against the stock mcap reader, on clean and torn files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType

from tests.analysis.mcapfix import tear, write_mcap
from tests.analysis.sessionfix import T0, Attempt, attempt_messages, spec
from trialrunner.analysis.read import load_recording


def _stock(path: Path) -> dict[str, list[tuple[int, dict]]]:
    out: dict[str, list[tuple[int, dict]]] = {}
    with path.open("rb") as f:
        for _, ch, m in make_reader(f).iter_messages(log_time_order=False):
            out.setdefault(ch.topic, []).append((m.log_time, json.loads(m.data)))
    return out


@pytest.mark.parametrize(
    ("compression", "chunked"),
    [
        (CompressionType.ZSTD, True),
        (CompressionType.LZ4, True),
        (CompressionType.NONE, True),
        (CompressionType.NONE, False),
    ],
)
def test_reads_every_message_as_the_stock_reader_does(
    tmp_path: Path, compression: CompressionType, chunked: bool
) -> None:
    path = tmp_path / "a.mcap"
    msgs = attempt_messages(Attempt(spec(1), steps=10), T0)
    meta = {"participant": {"id": "P1"}}
    write_mcap(path, msgs, meta, compression=compression, use_chunking=chunked)
    rec = load_recording(path)
    assert not rec.torn and rec.error is None
    assert rec.topics == _stock(path)
    assert rec.metadata == {"participant": {"id": "P1"}}
    only = load_recording(path, ["/ft"])
    assert list(only.topics) == ["/ft"] and only.topics["/ft"] == rec.topics["/ft"]


@pytest.mark.parametrize("keep", [0.05, 0.3, 0.7, 0.97])
def test_a_torn_file_yields_a_prefix_of_its_messages(tmp_path: Path, keep: float) -> None:
    path = tmp_path / "a.mcap"
    write_mcap(path, attempt_messages(Attempt(spec(1), steps=20), T0))
    full = _stock(path)
    tear(path, keep)
    rec = load_recording(path)
    assert rec.torn
    for topic, msgs in rec.topics.items():
        assert msgs == full[topic][: len(msgs)]
    if keep >= 0.3:
        assert sum(map(len, rec.topics.values())) > 0


def test_not_an_mcap_file(tmp_path: Path) -> None:
    path = tmp_path / "x.mcap"
    path.write_bytes(b"hello world, not mcap")
    rec = load_recording(path)
    assert rec.torn and rec.topics == {} and "not an MCAP" in (rec.error or "")


def test_reads_what_the_project_recorder_writes(tmp_path: Path) -> None:
    from tests.analysis.mcapfix import write_with_recorder

    path = tmp_path / "trial-001-a1.mcap"
    msgs = attempt_messages(Attempt(spec(1), steps=10), T0)
    write_with_recorder(
        path, msgs, {"participant": {"id": "P1"}}, (("protocol.yaml", "text/yaml", b"x: 1"),)
    )
    rec = load_recording(path)
    assert not rec.torn and rec.error is None
    stock = _stock(path)
    assert rec.topics == stock
    assert rec.metadata["participant"] == {"id": "P1"}
    assert {t: len(m) for t, m in rec.topics.items() if t != "/recorder"} == {
        t: sum(1 for topic, _, _ in msgs if topic == t) for t in {t for t, _, _ in msgs}
    }


def test_an_empty_file_is_empty_not_torn(tmp_path: Path) -> None:
    path = tmp_path / "trial-001-a1.mcap"
    path.write_bytes(b"")  # nothing was ever written (e.g. the disk was full)
    rec = load_recording(path)
    assert rec.empty and not rec.torn and rec.topics == {}
    assert rec.error is not None and "empty (0 bytes)" in rec.error
