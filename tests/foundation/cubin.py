"""Registers a thread of each kernel in a CUDA cubin (an ELF file): the ``EIATTR_REGCOUNT`` attributes of its
``.nv.info`` sections, each naming a kernel by its symbol index. What ``cuobjdump --dump-resource-usage``
prints, without the CUDA toolkit's binaries."""

from __future__ import annotations

import struct
from pathlib import Path

EIATTR_REGCOUNT = 0x2F
EIFMT_SVAL = 0x04  # a 16-bit length, then that many bytes
EIFMT_HVAL = 0x03  # a 16-bit value
EIFMT_BVAL = 0x02  # an 8-bit value, padded


def _sections(b: bytes) -> list[tuple[str, tuple]]:
    (shoff,) = struct.unpack_from("<Q", b, 0x28)
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", b, 0x3A)
    raw = [struct.unpack_from("<IIQQQQIIQQ", b, shoff + i * shentsize) for i in range(shnum)]
    names = raw[shstrndx][4]
    return [(b[names + s[0] : b.index(b"\0", names + s[0])].decode(), s) for s in raw]


def _symbols(b: bytes, sections: list[tuple[str, tuple]]) -> list[str]:
    for name, s in sections:
        if name == ".symtab":
            offset, size, link = s[4], s[5], s[6]
            strings = sections[link][1][4]
            out = []
            for o in range(offset, offset + size, 24):
                (n,) = struct.unpack_from("<I", b, o)
                out.append(b[strings + n : b.index(b"\0", strings + n)].decode())
            return out
    raise ValueError("no symbol table")


def registers(path: Path) -> dict[str, int]:
    """Kernel symbol -> registers a thread."""
    b = path.read_bytes()
    if b[:4] != b"\x7fELF" or b[4] != 2:
        raise ValueError(f"{path}: not a 64-bit ELF cubin")
    sections = _sections(b)
    symbols = _symbols(b, sections)
    out: dict[str, int] = {}
    for name, s in sections:
        if not (name == ".nv.info" or name.startswith(".nv.info.")):
            continue
        o, end = s[4], s[4] + s[5]
        while o < end:
            fmt, attr = b[o], b[o + 1]
            if fmt == EIFMT_SVAL:
                (length,) = struct.unpack_from("<H", b, o + 2)
                if attr == EIATTR_REGCOUNT:
                    symbol, count = struct.unpack_from("<II", b, o + 4)
                    out[symbols[symbol]] = count
                o += 4 + length
            elif fmt in (EIFMT_HVAL, EIFMT_BVAL):
                o += 4
            else:
                o += 2
    return out
