"""The contact sheet: pictures tiled in order, each centred in its cell, shrunk by block means,
and written as a PNG that reads back pixel for pixel; a file that is not a PNG is refused."""

from __future__ import annotations

import numpy as np

from stitchmesh import contact_sheet as cs


def _image(h, w, value):
    return np.full((h, w, 3), value, np.uint8)


def test_pictures_are_tiled_in_order_each_centred_in_its_cell():
    images = [_image(10, 20, 10), _image(6, 8, 20), _image(10, 10, 30)]
    out = cs.tile(images, columns=2, gap=2)
    assert out.shape == (2 * 10 + 3 * 2, 2 * 20 + 3 * 2, 3)
    assert (out[2:12, 2:22] == 10).all()                          # first cell, full
    assert (out[2 + 2:2 + 8, 24 + 6:24 + 14] == 20).all()         # second, centred
    assert (out[14:24, 2 + 5:2 + 15] == 30).all()                 # third, next row
    inked = sum(int((out == v).all(axis=2).sum()) for v in (10, 20, 30))
    assert inked == 10 * 20 + 6 * 8 + 10 * 10                     # nothing else drawn


def test_shrinking_takes_the_mean_of_each_block():
    rng = np.random.default_rng(3)
    px = rng.integers(0, 256, (7, 9, 3)).astype(np.uint8)
    small = cs.shrink(px, 2)
    assert small.shape == (3, 4, 3)
    want = px[:6, :8].reshape(3, 2, 4, 2, 3).mean(axis=(1, 3))
    assert np.abs(small.astype(float) - want).max() < 1.0


def test_a_sheet_reads_back_pixel_for_pixel_and_a_bad_picture_is_refused(tmp_path):
    rng = np.random.default_rng(4)
    px = rng.integers(0, 256, (12, 17, 3)).astype(np.uint8)
    path = str(tmp_path / "a.png")
    cs.write_png(px, path)
    assert np.array_equal(cs.read_png(path), px)
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not a png")
    assert cs.main([str(tmp_path / "sheet.png"), path, str(bad)]) == 2
    assert not (tmp_path / "sheet.png").exists()
    assert cs.main([str(tmp_path / "sheet.png"), path, path]) == 0
    assert cs.read_png(str(tmp_path / "sheet.png")).shape == (6 + 16, 2 * 8 + 24, 3)
