"""JSON encoding of recorded messages: ``encode_message`` (orjson) against the
standard library's C encoder with the same options, on the paper's topic mix.

Prints the mean time per message of each, best of ``--repeats``, and their ratio,
both measured in this run, and checks that both give the same values back.

    python bench/json_encoding.py [--messages N] [--repeats R] [--json]
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from typing import Any

from recorder_throughput import paper_messages

from trialrunner.recording.jsonenc import encode_message

_stdlib = json.JSONEncoder(separators=(",", ":"), sort_keys=True, allow_nan=False).encode


def stdlib(message: Any) -> bytes:
    return _stdlib(message).encode()


def per_message_us(encode: Callable[[Any], bytes], messages: list[Any], repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for m in messages:
            encode(m)
        best = min(best, time.perf_counter() - t0)
    return best / len(messages) * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=200_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    messages = [m for _, _, m in paper_messages(args.messages)][: args.messages]
    assert all(json.loads(encode_message(m)) == json.loads(stdlib(m)) for m in messages)
    ours = per_message_us(encode_message, messages, args.repeats)
    base = per_message_us(stdlib, messages, args.repeats)
    result = {
        "messages": len(messages),
        "encode_message_us": round(ours, 3),
        "stdlib_json_us": round(base, 3),
        "speedup": round(base / ours, 2),
    }
    if args.json:
        print(json.dumps(result))
    else:
        for k, v in result.items():
            print(f"{k:>18}: {v}")


if __name__ == "__main__":
    main()
