"""Fixtures for the recording tests: tiny real filesystems for fault injection."""

from __future__ import annotations

import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest


def _mount(target: Path, options: str) -> None:
    target.mkdir(parents=True, exist_ok=True)
    subprocess.run(
        ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(target)],
        check=True,
        capture_output=True,
    )


def _umount(target: Path) -> None:
    subprocess.run(["umount", "-l", str(target)], check=False, capture_output=True)


@pytest.fixture
def tiny_fs(tmp_path: Path) -> Iterator[Path]:
    """A 256 KiB tmpfs: a real filesystem that runs out of space (ENOSPC)."""
    target = tmp_path / "tiny"
    _mount(target, "size=256k,mode=0755")
    try:
        yield target
    finally:
        _umount(target)


@pytest.fixture
def readonly_fs(tmp_path: Path) -> Iterator[Path]:
    """A read-only tmpfs: no one, not even root, may create files in it (EROFS)."""
    target = tmp_path / "ro"
    _mount(target, "ro,size=64k")
    try:
        yield target
    finally:
        _umount(target)
