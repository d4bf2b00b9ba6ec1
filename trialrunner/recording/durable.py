"""Durability helpers: what must reach the disk before a step counts as done.

An fsync'ed file can still vanish after a power cut if the directory entry that
names it was not made durable too (POSIX leaves that to an fsync of the folder).
"""

from __future__ import annotations

import os
from pathlib import Path


def fsync_dir(path: Path) -> None:
    """Make the entries of folder ``path`` (files created or renamed in it) durable."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
