"""The record sealed into every cached library: its cache key, size and content hash.

A library is compiled under a temporary name, sealed (the record is appended to the file)
and renamed into place, so the library and its record appear in one atomic step. Before a
cached library is loaded, :func:`damage` checks the record: a truncated, empty, half-written
or replaced file is refused instead of loaded (loading a truncated library maps pages past
its end and kills the process with SIGBUS). The dynamic loader ignores bytes after the
ELF/Mach-O contents, so a sealed library loads as before.
"""

from __future__ import annotations

import hashlib
import os
import struct
from pathlib import Path

#: 16 magic bytes, the 32-byte hash of the cache key, the size of what precedes the record
#: and the SHA-256 of it.
_MAGIC = b"\0robot-ocp-lib1\0"
_RECORD = struct.Struct("<16s32sQ32s")

#: path -> (device, inode, size, mtime) of a library found intact by this process.
_INTACT: dict[str, tuple[int, int, int, int]] = {}


def _identity(st: os.stat_result) -> tuple[int, int, int, int]:
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


def seal(path: Path, key: bytes) -> None:
    """Append the record of ``path``'s current contents, made for cache ``key`` (32 bytes)."""
    with open(path, "r+b") as fh:
        body = fh.read()
        fh.write(_RECORD.pack(_MAGIC, key, len(body), hashlib.sha256(body).digest()))


def damage(path: Path, key: bytes) -> str | None:
    """What is wrong with the cached library ``path`` for cache ``key``, or None if intact."""
    with open(path, "rb") as fh:
        st = os.fstat(fh.fileno())
        if _INTACT.get(str(path)) == _identity(st):
            return None
        data = fh.read()
    if len(data) < _RECORD.size:
        return f"is damaged ({len(data)} bytes, no integrity record)"
    magic, got_key, size, digest = _RECORD.unpack_from(data, len(data) - _RECORD.size)
    body = memoryview(data)[: len(data) - _RECORD.size]
    if magic != _MAGIC:
        return f"is damaged ({len(data)} bytes, no integrity record)"
    if got_key != key:
        return "was replaced (its record is for another cache key)"
    if size != len(body):
        return f"is damaged (size {len(body)} bytes, recorded {size})"
    if hashlib.sha256(body).digest() != digest:
        return "is damaged (its content does not match its recorded hash)"
    _INTACT[str(path)] = _identity(st)
    return None
