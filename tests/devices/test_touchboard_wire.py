"""The DataStream parser: exact on clean input, resyncs after every kind of damage, fuzzed."""

from __future__ import annotations

import random

from hypothesis import given, settings
from hypothesis import strategies as st

from trialrunner.drivers.touchboard_wire import (
    DataStreamFrame,
    DataStreamParser,
    encode_frame,
    is_consistent,
)


def make_frame(seed: int) -> DataStreamFrame:
    rng = random.Random(seed)
    fdat = tuple(rng.randrange(0, 1024) for _ in range(13))
    bval = tuple(rng.randrange(0, 256) * 4 for _ in range(13))
    return DataStreamFrame(
        touch=tuple(rng.randrange(2) for _ in range(13)),
        tths=(40,) * 13,
        rths=(20,) * 13,
        fdat=fdat,
        bval=bval,
        diff=tuple(b - f for b, f in zip(bval, fdat, strict=True)),
    )


FRAMES = [make_frame(i) for i in range(20)]
STREAM = b"".join(encode_frame(f) for f in FRAMES)


def test_exact_bytes_of_a_frame() -> None:
    frame = DataStreamFrame(
        touch=(0,) * 13,
        tths=(40,) * 13,
        rths=(20,) * 13,
        fdat=(700,) * 12 + (5,),
        bval=(704,) * 12 + (0,),
        diff=(4,) * 12 + (-5,),
    )
    data = encode_frame(frame)
    assert data.startswith(b"TOUCH: 0 0 0 0 0 0 0 0 0 0 0 0 0\r\nTTHS: 40 ")
    assert data.endswith(b"DIFF: 4 4 4 4 4 4 4 4 4 4 4 4 -5\r\n")
    assert DataStreamParser().feed(data) == [frame]


def test_clean_stream_in_one_chunk_and_byte_by_byte() -> None:
    assert DataStreamParser().feed(STREAM) == FRAMES
    parser = DataStreamParser()
    out = [f for i in range(len(STREAM)) for f in parser.feed(STREAM[i : i + 1])]
    assert out == FRAMES
    assert parser.stats.frames == 20
    assert parser.stats.malformed_lines == 0


def test_joining_mid_frame_waits_for_a_complete_group() -> None:
    parser = DataStreamParser()
    start = STREAM.index(b"FDAT")  # connected in the middle of frame 0
    assert parser.feed(STREAM[start:]) == FRAMES[1:]


def test_startup_error_line_and_unknown_text_are_ignored() -> None:
    parser = DataStreamParser()
    data = b"error setting up MPR121\r\nno error\r\n" + STREAM
    assert parser.feed(data) == FRAMES
    assert parser.stats.unknown_lines == 2


def test_garbage_inside_a_frame_loses_only_that_frame() -> None:
    frame_len = len(encode_frame(FRAMES[0]))
    cut = 3 * frame_len + 17  # inside frame 3's first line
    data = STREAM[:cut] + b"\x00\xffjunk" + STREAM[cut:]
    parser = DataStreamParser()
    assert parser.feed(data) == FRAMES[:3] + FRAMES[4:]
    assert parser.stats.malformed_lines == 1


def test_missing_line_drops_the_partial_group_and_resyncs() -> None:
    lines = STREAM.split(b"\r\n")
    del lines[6 * 5 + 3]  # frame 5's FDAT
    parser = DataStreamParser()
    assert parser.feed(b"\r\n".join(lines)) == FRAMES[:5] + FRAMES[6:]
    assert parser.stats.discarded_groups == 1


def test_overlong_line_is_discarded_up_to_the_next_newline() -> None:
    data = encode_frame(FRAMES[0]) + b"FDAT: " + b"1 " * 500 + b"\r\n" + encode_frame(FRAMES[1])
    parser = DataStreamParser()
    out = [f for i in range(0, len(data), 7) for f in parser.feed(data[i : i + 7])]
    assert out == FRAMES[:2]
    assert parser.stats.overlong_lines == 1


def test_values_out_of_range_or_inconsistent_are_rejected() -> None:
    good = encode_frame(FRAMES[0])
    bad_range = good.replace(b"TTHS: 40", b"TTHS: 400", 1)
    assert DataStreamParser().feed(bad_range) == []
    f = FRAMES[0]
    # a DIFF that is not BVAL - FDAT: a corrupted digit that kept the line well-formed
    wrong = DataStreamFrame(f.touch, f.tths, f.rths, f.fdat, f.bval, (f.diff[0] + 1, *f.diff[1:]))
    assert not is_consistent(wrong)
    assert DataStreamParser().feed(encode_frame(wrong)) == []
    assert DataStreamParser().feed(good.replace(b"TTHS: 40", b"TTHS: 040", 1)) == []


def test_reset_forgets_a_partial_line() -> None:
    parser = DataStreamParser()
    parser.feed(STREAM[:40])
    parser.reset()
    assert parser.feed(STREAM[len(encode_frame(FRAMES[0])) :]) == FRAMES[1:]


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600))
def test_fuzz_random_bytes_never_crash_or_yield_an_invalid_frame(data: bytes) -> None:
    for frame in DataStreamParser().feed(data):
        assert is_consistent(frame)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(0, len(STREAM)), st.binary(min_size=1, max_size=20)),
        max_size=6,
    ),
    st.integers(1, 64),
)
def test_fuzz_damaged_stream_yields_only_sent_frames_in_order(
    damage: list[tuple[int, bytes]], chunk: int
) -> None:
    data = STREAM
    for pos, junk in sorted(damage, reverse=True):
        if any(b not in b"0123456789 -" for b in junk):  # see touchboard_wire: no checksum
            data = data[:pos] + junk + data[pos:]
    parser = DataStreamParser()
    out = [f for i in range(0, len(data), chunk) for f in parser.feed(data[i : i + chunk])]
    positions = [FRAMES.index(f) for f in out]  # raises if a frame was never sent
    assert positions == sorted(set(positions))
    assert len(out) >= len(FRAMES) - len(damage)  # each insertion costs at most one frame
