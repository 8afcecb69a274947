"""BCC (binary curve collection, Cem Yuksel's yarn-model format): read and write.

Little-endian. A 64-byte header: ``b"BCC"``, the byte 0x44 (4-byte integers and floats), two
characters of curve type (``C0`` uniform Catmull-Rom, ``PL`` poly-line), the byte 3
(dimensions), the up axis byte (1 = y, 2 = z), uint64 curve count, uint64 total control points,
40 bytes of file information. Then per curve: int32 n (negative: closed, |n| points) and |n|
float32 xyz. Counts are checked against the file's size before anything is allocated.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass

import numpy as np

from stitchmesh.errors import SchemaError
from stitchmesh.formats.atomic import write_bytes

MAGIC = b"BCC"
INT_FLOAT_SIZES = 0x44
CURVE_TYPES = ("C0", "PL")
UP_AXES = {1: "y", 2: "z"}
HEADER = struct.Struct("<3sB2sBBQQ40s")
assert HEADER.size == 64


@dataclass
class CurveSet:
    """curves: list of (n_i, 3) float32 control points; closed: (C,) bool; curve_type: "C0" or
    "PL"; up: "y" or "z"; info: up to 40 bytes of text."""

    curves: list[np.ndarray]
    closed: np.ndarray
    curve_type: str = "C0"
    up: str = "y"
    info: str = ""


def write_bcc(path: str, cs: CurveSet) -> None:
    """Write ``cs`` atomically (positions stored as float32), the bytes made in memory first (a
    full disk: DiskFullError, nothing left behind)."""
    if cs.curve_type not in CURVE_TYPES:
        raise ValueError(f"curve type {cs.curve_type!r} is not one of {CURVE_TYPES}")
    if len(cs.curves) != len(cs.closed):
        raise ValueError("one closed flag per curve is needed")
    up = {v: k for k, v in UP_AXES.items()}[cs.up]
    total = sum(len(c) for c in cs.curves)
    info = cs.info.encode("utf-8")[:40].ljust(40, b"\0")
    parts = [HEADER.pack(MAGIC, INT_FLOAT_SIZES, cs.curve_type.encode("ascii"), 3, up,
                         len(cs.curves), total, info)]
    for points, closed in zip(cs.curves, cs.closed):
        p = np.ascontiguousarray(points, dtype="<f4").reshape(-1, 3)
        if not len(p) or not np.isfinite(p).all():
            raise ValueError("every curve needs finite control points")
        parts.append(struct.pack("<i", -len(p) if closed else len(p)))
        parts.append(p.tobytes())
    write_bytes(path, b"".join(parts))


def _fail(message: str, path: str, element: str) -> None:
    raise SchemaError(message, path=path, element=element,
                      fix="write the file again with a BCC writer; it is truncated or damaged")


def read_bcc(path: str) -> CurveSet:
    """Read and validate a BCC file (SchemaError naming the byte offset or curve otherwise)."""
    if not os.path.isfile(path):
        raise SchemaError("file not found", path=path, fix="check the path")
    size = os.path.getsize(path)
    with open(path, "rb") as fh:
        head = fh.read(HEADER.size)
        if len(head) < HEADER.size:
            _fail(f"the file has {len(head)} bytes, fewer than the 64-byte header", path, "header")
        magic, sizes, ctype, dims, up, n_curves, n_points, info = HEADER.unpack(head)
        if magic != MAGIC:
            _fail(f"not a BCC file (it starts with {magic!r})", path, "byte 0")
        if sizes != INT_FLOAT_SIZES:
            _fail(f"byte 3 is 0x{sizes:02x}: only 4-byte integers and floats (0x44) are read",
                  path, "byte 3")
        ctype = ctype.decode("ascii", "replace")
        if ctype not in CURVE_TYPES:
            _fail(f"curve type {ctype!r} is not one of {', '.join(CURVE_TYPES)}", path, "byte 4")
        if dims != 3:
            _fail(f"{dims} dimensions: only 3 are read", path, "byte 6")
        if up not in UP_AXES:
            _fail(f"up axis byte {up} is neither 1 (y) nor 2 (z)", path, "byte 7")
        body = size - HEADER.size
        if n_curves * 4 + n_points * 12 != body:
            _fail(f"the header promises {n_curves} curves and {n_points} points "
                  f"({n_curves * 4 + n_points * 12} bytes), the file holds {body} after it",
                  path, "bytes 8-23")
        data = fh.read(body)
    curves, closed, pos, seen = [], np.zeros(n_curves, dtype=bool), 0, 0
    for k in range(n_curves):
        (n,) = struct.unpack_from("<i", data, pos)
        pos += 4
        count = abs(n)
        if count == 0 or pos + 12 * count > len(data):
            _fail(f"curve {k} claims {count} points", path, f"curve {k} (byte {HEADER.size + pos - 4})")
        p = np.frombuffer(data, dtype="<f4", count=3 * count, offset=pos).reshape(count, 3)
        if not np.isfinite(p).all():
            _fail(f"curve {k} has a control point that is NaN or infinite", path, f"curve {k}")
        curves.append(p.astype(np.float32))
        closed[k] = n < 0
        pos += 12 * count
        seen += count
    if seen != n_points:
        _fail(f"the curves hold {seen} points, the header says {n_points}", path, "bytes 16-23")
    return CurveSet(curves, closed, ctype, UP_AXES[up], info.rstrip(b"\0").decode("utf-8", "replace"))


def curves_from_yarns(yarns, up: str = "y", info: str = "") -> CurveSet:
    """The yarns of a yarn group (formats.mesh.YarnSet) as C0 curves: open yarns keep their end
    tangent points, which BCC readers take as the phantom end points."""
    off = yarns.yarn_offsets
    curves = [np.asarray(yarns.point_position[off[y]:off[y + 1]], dtype=np.float32)
              for y in range(yarns.n_yarns)]
    return CurveSet(curves, np.asarray(yarns.yarn_closed, bool), "C0", up, info)
