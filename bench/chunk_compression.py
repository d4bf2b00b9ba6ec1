"""Chunk compression: size and CPU of each zstd level (and lz4) on real recordings.

Runs the paper's study for one simulated participant (or reads the recordings under
``--dir``), takes every chunk's records out of the files as written, and compresses
them again the way the recorder does (one context per file, one call per chunk) at
each level, in the same run. Prints, per setting, the compressed bytes, the ratio to
zstd's default level 3, and the CPU seconds spent compressing.

    python bench/chunk_compression.py [--dir RECORDINGS] [--json]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

import lz4.frame  # type: ignore[import-untyped]
import zstandard
from mcap.records import Chunk
from mcap.stream_reader import StreamReader

from trialrunner.modes.dry_run import DryRunJob, run_participant

REPO = Path(__file__).resolve().parent.parent
LEVELS = (1, 3, 5, 7, 9)


def chunk_records(root: Path) -> list[bytes]:
    """The uncompressed records of every chunk in every attempt recording under root."""
    out = []
    for path in sorted(root.rglob("trial-*.mcap")):
        with path.open("rb") as f:
            for record in StreamReader(f, skip_magic=False, emit_chunks=True).records:
                if isinstance(record, Chunk):
                    out.append(_decompress(record))
    return out


def _decompress(chunk: Chunk) -> bytes:
    if chunk.compression == "zstd":
        return zstandard.ZstdDecompressor().decompress(
            chunk.data, max_output_size=chunk.uncompressed_size
        )
    if chunk.compression == "lz4":
        return bytes(lz4.frame.decompress(chunk.data))
    return bytes(chunk.data)


def _measure(compress: Any, chunks: list[bytes]) -> tuple[int, float]:
    t0 = time.process_time()
    size = sum(len(compress(c)) for c in chunks)
    return size, time.process_time() - t0


def measure(chunks: list[bytes]) -> dict[str, Any]:
    rows: dict[str, dict[str, float]] = {}
    for level in LEVELS:
        size, cpu = _measure(zstandard.ZstdCompressor(level=level).compress, chunks)
        rows[f"zstd-{level}"] = {"bytes": size, "cpu_s": round(cpu, 3)}
    size, cpu = _measure(lz4.frame.compress, chunks)
    rows["lz4"] = {"bytes": size, "cpu_s": round(cpu, 3)}
    base = rows["zstd-3"]["bytes"]
    for row in rows.values():
        row["ratio_to_zstd_3"] = round(row["bytes"] / base, 3)
    return {
        "chunks": len(chunks),
        "uncompressed_bytes": sum(map(len, chunks)),
        "settings": rows,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dir", type=Path, help="recordings to read (default: a fresh dry run)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.dir is not None:
        result = measure(chunk_records(args.dir))
    else:
        with tempfile.TemporaryDirectory() as tmp:
            protocol = REPO / "protocols/erickson2018-dressing.yaml"
            run_participant(DryRunJob(protocol, REPO / "rigs/sim.yaml", Path(tmp), 1, 0))
            result = measure(chunk_records(Path(tmp)))
    if args.json:
        print(json.dumps(result))
        return
    print(f"{result['chunks']} chunks, {result['uncompressed_bytes']} bytes uncompressed")
    for name, row in result["settings"].items():
        print(
            f"{name:>8}: {row['bytes']:>10} bytes  {row['ratio_to_zstd_3']:.3f}×  {row['cpu_s']} s"
        )


if __name__ == "__main__":
    main()
