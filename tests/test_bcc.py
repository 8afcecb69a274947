"""BCC files: exact round trip (float32), and damaged files refused naming where, before any
allocation the header could force."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stitchmesh.errors import SchemaError
from stitchmesh.formats.bcc import CurveSet, read_bcc, write_bcc


def sample(seed: int = 0) -> CurveSet:
    rng = np.random.default_rng(seed)
    curves = [rng.standard_normal((n, 3)).astype(np.float32) for n in (4, 7, 1, 12)]
    return CurveSet(curves, np.array([False, True, False, True]), "C0", "z", "stitchmesh test")


def test_round_trip_is_exact(tmp_path):
    cs = sample()
    path = str(tmp_path / "y.bcc")
    write_bcc(path, cs)
    back = read_bcc(path)
    assert back.curve_type == "C0" and back.up == "z" and back.info == "stitchmesh test"
    assert (back.closed == cs.closed).all()
    for a, b in zip(cs.curves, back.curves):
        assert a.dtype == b.dtype == np.float32 and np.array_equal(a, b)


@pytest.mark.parametrize("offset, value, words", [
    (0, b"XCC", "not a BCC file"), (3, b"\x88", "byte 3"), (4, b"Q9", "curve type"),
    (6, b"\x02", "dimensions"), (7, b"\x05", "up axis"),
    (8, struct.pack("<Q", 2 ** 60), "promises"), (64, struct.pack("<i", 0), "claims 0 points"),
])
def test_damaged_headers_and_counts_are_refused_by_position(tmp_path, offset, value, words):
    path = tmp_path / "y.bcc"
    write_bcc(str(path), sample())
    data = bytearray(path.read_bytes())
    data[offset:offset + len(value)] = value
    path.write_bytes(bytes(data))
    with pytest.raises(SchemaError, match=words) as info:
        read_bcc(str(path))
    assert str(path) in str(info.value)


def test_truncated_files_are_refused(tmp_path):
    path = tmp_path / "y.bcc"
    write_bcc(str(path), sample())
    data = path.read_bytes()
    for cut in (0, 10, 63, 64, 70, len(data) - 1):
        path.write_bytes(data[:cut])
        with pytest.raises(SchemaError):
            read_bcc(str(path))


@settings(max_examples=200, deadline=2000)
@given(st.binary(max_size=300))
def test_any_bytes_read_or_are_refused(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("bcc") / "f.bcc"
    path.write_bytes(data)
    try:
        read_bcc(str(path))
    except SchemaError:
        pass
