"""The superblock's file-consistency flags, cleared on a copy (what `h5clear -s` does).

A writer killed while it has a finished file open in plain (non-SWMR) "a" mode, for the
final attributes, leaves the superblock's write-access flag set without the SWMR one:
libhdf5 then refuses every open ("file is already open for write" plainly, "not already
open for SWMR writing" as an SWMR reader), for good. The data is whole (the attributes
are written after every row is flushed and the SWMR file closed), so a repair reads a
copy with the flags cleared. Superblock versions 2 and 3 only (the only ones LIBVER
makes): signature (8 bytes), version, size of offsets, size of lengths, the flags, four
addresses, then a Jenkins lookup3 checksum of all before it (HDF5 file format spec,
"Superblock", versions 2 and 3)."""

from __future__ import annotations

from pathlib import Path

SIGNATURE = b"\x89HDF\r\n\x1a\n"
WRITE_ACCESS = 0x01  # H5F_SUPER_WRITE_ACCESS
SWMR_WRITE_ACCESS = 0x04  # H5F_SUPER_SWMR_WRITE_ACCESS
_FLAGS_AT = 11
_M = 0xFFFFFFFF


def _rot(x: int, k: int) -> int:
    return ((x << k) | (x >> (32 - k))) & _M


def lookup3(data: bytes, initval: int = 0) -> int:
    """Bob Jenkins' lookup3 `hashlittle`, as libhdf5's H5_checksum_lookup3."""
    n = len(data)
    v = [(0xDEADBEEF + n + initval) & _M] * 3  # a, b, c
    if n == 0:
        return v[2]
    blocks = [data[at : at + 12] for at in range(0, n, 12)]
    for at, block in enumerate(blocks):
        words = block.ljust(12, b"\0")  # the last 1-12 bytes; missing ones add nothing
        v = [(x + int.from_bytes(words[4 * i : 4 * i + 4], "little")) & _M for i, x in enumerate(v)]
        if at == len(blocks) - 1:
            break
        for k in (4, 6, 8, 16, 19, 4):  # mix(a, b, c): a -= c; a ^= rot(c, k); c += b, roles turning
            a, b, c = v
            a = ((a - c) & _M) ^ _rot(c, k)
            v = [b, (c + b) & _M, a]
    for step, k in enumerate((14, 11, 25, 16, 4, 14, 24)):  # final(a, b, c): x ^= y; x -= rot(y, k)
        x, y = ((2, 1), (0, 2), (1, 0))[step % 3]
        v[x] = ((v[x] ^ v[y]) - _rot(v[y], k)) & _M
    return v[2]


def _superblock(head: bytes) -> int | None:
    """The length of a version 2/3 superblock before its checksum, or None (not one)."""
    if len(head) < 12 or head[:8] != SIGNATURE or head[8] not in (2, 3) or head[9] not in (4, 8):
        return None
    end = 12 + 4 * head[9]
    return end if len(head) >= end + 4 else None


def left_open_for_write(path: Path) -> bool:
    """Whether the file's superblock says a plain (non-SWMR) writer has it open: what a
    writer killed mid-way through writing a closed file's final attributes leaves."""
    with path.open("rb") as fh:
        head = fh.read(64)
    if _superblock(head) is None:
        return False
    flags = head[_FLAGS_AT]
    return bool(flags & WRITE_ACCESS) and not flags & SWMR_WRITE_ACCESS


def clear_flags(path: Path) -> None:
    """Clear the superblock's consistency flags of the file at `path` in place (give it a
    copy) and rewrite the checksum. Raises ValueError when its superblock is not one of
    versions 2/3 or its checksum is already wrong (not a file to touch); OSError."""
    with path.open("rb+") as fh:
        head = fh.read(64)
        end = _superblock(head)
        if end is None:
            raise ValueError("not an HDF5 file with a version 2 or 3 superblock")
        if lookup3(head[:end]) != int.from_bytes(head[end : end + 4], "little"):
            raise ValueError("its superblock checksum is wrong")
        fixed = head[:_FLAGS_AT] + b"\0" + head[_FLAGS_AT + 1 : end]
        fh.seek(0)
        fh.write(fixed + lookup3(fixed).to_bytes(4, "little"))
