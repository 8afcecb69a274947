"""A scene's contact sheet: its stage pictures (stitchmesh-render's PNGs, in stage order:
input and labels, stitch mesh by stitch type, relaxed mesh by stretch, yarns before and after
relaxation, close-ups) tiled into one PNG at half size, so the whole build is seen at a
glance. ``python -m stitchmesh.contact_sheet OUT.png IN.png ...`` (make writes
``build/pictures/<scene>-contact-sheet.png`` for scenes with the pictures output)."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from stitchmesh import cli
from stitchmesh.errors import ConfigError
from stitchmesh.formats.atomic import write_bytes

PROG = "stitchmesh-contact-sheet"
COLUMNS = 2
SHRINK = 2                  # each picture at 1 / SHRINK of its size
BACKGROUND = 255


def read_png(path: str) -> np.ndarray:
    """(h, w, 3) uint8 pixels of a PNG, top row first."""
    import vtk
    from vtk.util.numpy_support import vtk_to_numpy

    reader = vtk.vtkPNGReader()
    if not reader.CanReadFile(path):
        raise ConfigError("not a readable PNG", path=path, fix="render it again (make)")
    reader.SetFileName(path)
    reader.Update()
    img = reader.GetOutput()
    w, h, _ = img.GetDimensions()
    px = vtk_to_numpy(img.GetPointData().GetScalars()).reshape(h, w, -1)[::-1]
    if px.shape[2] == 4:                         # on white, by alpha
        a = px[:, :, 3:4].astype(np.float64) / 255
        px = (px[:, :, :3] * a + BACKGROUND * (1 - a)).astype(np.uint8)
    elif px.shape[2] == 1:
        px = np.repeat(px, 3, axis=2)
    return np.ascontiguousarray(px[:, :, :3])


def shrink(px: np.ndarray, k: int) -> np.ndarray:
    """(h // k, w // k, 3): the mean of every k x k block."""
    h, w = px.shape[0] // k * k, px.shape[1] // k * k
    return px[:h, :w].reshape(h // k, k, w // k, k, 3).mean(axis=(1, 3)).astype(np.uint8)


def tile(images: list[np.ndarray], columns: int = COLUMNS, gap: int = 8) -> np.ndarray:
    """(H, W, 3) the images in rows of ``columns`` cells, each cell the largest image's size,
    every image centred in its cell."""
    ch = max(im.shape[0] for im in images)
    cw = max(im.shape[1] for im in images)
    rows = -(-len(images) // columns)
    cols = min(columns, len(images))
    out = np.full((rows * ch + (rows + 1) * gap, cols * cw + (cols + 1) * gap, 3), BACKGROUND,
                  np.uint8)
    for i, im in enumerate(images):
        r, c = divmod(i, columns)
        y = gap + r * (ch + gap) + (ch - im.shape[0]) // 2
        x = gap + c * (cw + gap) + (cw - im.shape[1]) // 2
        out[y:y + im.shape[0], x:x + im.shape[1]] = im
    return out


def write_png(px: np.ndarray, path: str) -> None:
    import vtk
    from vtk.util.numpy_support import numpy_to_vtk, vtk_to_numpy

    h, w, _ = px.shape
    img = vtk.vtkImageData()
    img.SetDimensions(w, h, 1)
    img.GetPointData().SetScalars(numpy_to_vtk(np.ascontiguousarray(px[::-1]).reshape(-1, 3),
                                               deep=True))
    writer = vtk.vtkPNGWriter()          # made in memory, then written with os writes, so a
    writer.WriteToMemoryOn()             # full disk is reported (VTK's own writer says nothing)
    writer.SetInputData(img)
    writer.Write()
    write_bytes(path, vtk_to_numpy(writer.GetResult()).tobytes())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("output", help="the contact sheet to write (.png)")
    ap.add_argument("pictures", nargs="+", help="the pictures, in order")
    ap.add_argument("--columns", type=int, default=COLUMNS)
    args = ap.parse_args(argv)

    def body() -> int:
        if not 1 <= args.columns <= 16:
            raise ConfigError(f"--columns {args.columns} out of range", element="--columns",
                              fix="use 1 to 16 columns")
        images = [shrink(read_png(p), SHRINK) for p in args.pictures]
        write_png(tile(images, args.columns), args.output)
        print(f"{PROG}: wrote {args.output} ({len(images)} pictures)", file=sys.stderr)
        return 0

    return cli.run(PROG, body)


if __name__ == "__main__":
    sys.exit(main())
