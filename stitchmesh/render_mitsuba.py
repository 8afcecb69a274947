"""stitchmesh-render --engine mitsuba: path-traced pictures of yarn-model files with Mitsuba 3
(the optional extra ``.[render]``). The scene is built by render_scene; this module picks the
Mitsuba variant, renders in passes (progress on stderr) and writes PNG (and EXR)."""

from __future__ import annotations

import glob
import logging
import os
import re
import subprocess
import sys
import tempfile
import time

import numpy as np

from stitchmesh.errors import ConfigError
from stitchmesh.render_scene import (GROUND_COLOUR, Camera, Settings, camera_for, curve_files,
                                     linear_rgb, yarn_bounds, yarn_pieces)

INSTALL = "pip install -e '.[render]'"
LLVM_MIN = 17                  # Debian 12's LLVM 14/15 fail ("Cannot select: ... fminimum")
# where Debian/Ubuntu (libllvmNN), the LLVM apt repository and a local build put libLLVM
LLVM_GLOBS = ("/usr/lib/*/libLLVM*.so*", "/usr/lib/llvm-*/lib/libLLVM*.so*",
              "/usr/lib/libLLVM*.so*", "/usr/local/lib/libLLVM*.so*")
SCALAR, LLVM = "scalar_rgb", "llvm_ad_rgb"
PASSES = 8                     # spp is rendered in up to this many passes, one progress line each
_PROBE = ("import mitsuba as mi; mi.set_variant('llvm_ad_rgb'); "
          "mi.render(mi.load_dict(mi.cornell_box()), spp=1)")
_variant: str | None = None
log = logging.getLogger("stitchmesh")


def llvm_library() -> str | None:
    """$DRJIT_LIBLLVM_PATH, or the newest libLLVM of major version >= LLVM_MIN in the usual
    library folders, or None."""
    given = os.environ.get("DRJIT_LIBLLVM_PATH")
    if given:
        return given
    found = []
    for path in (p for pattern in LLVM_GLOBS for p in glob.glob(pattern)):
        m = re.search(r"libLLVM(?:-(\d+)|\.so\.(\d+))", os.path.basename(path))
        if m and int(m.group(1) or m.group(2)) >= LLVM_MIN:
            found.append((int(m.group(1) or m.group(2)), path))
    return max(found)[1] if found else None


def pick_variant() -> str:
    """The fastest Mitsuba variant that works here: llvm_ad_rgb (vectorised over the cores)
    when a libLLVM >= LLVM_MIN is there and a tiny render with it succeeds in a child process
    (a failing LLVM aborts its process), else scalar_rgb. Decided once per process."""
    global _variant
    if _variant is None:
        _variant = SCALAR
        lib = llvm_library()
        if lib:
            env = dict(os.environ, DRJIT_LIBLLVM_PATH=lib)
            try:
                ok = subprocess.run([sys.executable, "-c", _PROBE], env=env, timeout=300,
                                    capture_output=True).returncode == 0
            except subprocess.TimeoutExpired:
                ok = False
            if ok:
                os.environ["DRJIT_LIBLLVM_PATH"] = lib
                _variant = LLVM
            else:
                log.info("mitsuba: %s with %s fails here; using %s", LLVM, lib, SCALAR)
    return _variant


def load_mitsuba():
    """Mitsuba with its variant set (pick_variant); without it a ConfigError (exit 2) that
    gives the install command."""
    variant = pick_variant()
    try:
        import mitsuba as mi
    except ImportError as err:
        raise ConfigError(f"--engine mitsuba needs Mitsuba 3, which is not installed ({err})",
                          element="--engine", fix=f"install it: {INSTALL}") from None
    mi.set_variant(variant)
    return mi


def _look_at(mi, origin, target, up):
    return mi.ScalarTransform4f().look_at(origin=[float(v) for v in origin],
                                          target=[float(v) for v in target],
                                          up=[float(v) for v in up])


def _across(v: np.ndarray) -> np.ndarray:
    """A unit axis far from parallel to v (3,): an "up" for look_at along v."""
    return np.eye(3)[int(np.argmin(np.abs(v) / np.linalg.norm(v)))]


def sensor(mi, cam: Camera, settings: Settings, orthographic_half: float | None = None,
           pixel_format: str = "rgb") -> dict:
    """Mitsuba sensor dict: perspective from ``cam`` (vertical fov), or orthographic showing
    2 ``orthographic_half`` across the picture's width; a box pixel filter (render_image)."""
    dist = float(np.linalg.norm(cam.origin - cam.target))
    film = {"type": "hdrfilm", "width": settings.width, "height": settings.height,
            "pixel_format": pixel_format, "rfilter": {"type": "box"}}
    sampler = {"type": "independent", "sample_count": settings.spp}
    to_world = _look_at(mi, cam.origin, cam.target, cam.up)
    if orthographic_half is not None:
        h = float(orthographic_half)
        return {"type": "orthographic", "to_world": to_world @ mi.ScalarTransform4f().scale(
            [h, h, 1.0]), "near_clip": dist * 1e-3, "far_clip": dist * 10, "film": film,
            "sampler": sampler}
    return {"type": "perspective", "fov": float(cam.fov), "fov_axis": "y", "to_world": to_world,
            "near_clip": dist * 1e-3, "far_clip": dist * 10, "film": film, "sampler": sampler}


def yarn_bsdf(rgb) -> dict:
    """The yarn's material: Mitsuba's principled BSDF, rough (0.75) with a strong sheen (0.8,
    tinted 0.5): wool scatters light forward at grazing angles (the sheen lobe) and has no
    sharp highlight; a rough dielectric would add a clear-coat glint yarn does not have."""
    return {"type": "principled", "base_color": {"type": "rgb", "value": rgb},
            "roughness": 0.75, "sheen": 0.8, "sheen_tint": 0.5, "specular": 0.3}


def lights_and_ground(mi, bounds: np.ndarray, cam: Camera, up: np.ndarray,
                      ground: bool) -> dict:
    """A soft studio light: a square area light (size the yarns' extent, 3 extents away) in
    front of the yarns, above and to one side as the camera sees them, plus a dim constant
    environment; and, with ``ground``, a grey diffuse plane under the yarns (normal ``up``,
    the scene's up axis) that takes their shadows."""
    centre = 0.5 * (bounds[0] + bounds[1])
    extent = 0.5 * float(np.linalg.norm(bounds[1] - bounds[0]))
    front = (cam.origin - cam.target) / np.linalg.norm(cam.origin - cam.target)
    cam_up = cam.up - (cam.up @ front) * front
    cam_up = cam_up / np.linalg.norm(cam_up)
    side = np.cross(cam_up, front)
    towards = front + cam_up + 0.6 * side     # 47 degrees off the view axis: out of the picture
    pos = centre + 3 * extent * towards / np.linalg.norm(towards)
    light = _look_at(mi, pos, centre, _across(centre - pos)) @ mi.ScalarTransform4f().scale(
        [extent, extent, 1.0])
    out = {"environment": {"type": "constant", "radiance": {"type": "rgb", "value": 0.25}},
           "key": {"type": "rectangle",
                   "to_world": light,
                   "emitter": {"type": "area", "radiance": {"type": "rgb", "value": 9.0}}}}
    if ground:
        low = float(min(bounds[0] @ up, bounds[1] @ up))   # the corners span the up axis
        p0 = centre + (low - float(centre @ up)) * up
        out["ground"] = {"type": "rectangle",
                         "to_world": _look_at(mi, p0, p0 + up, _across(up)) @ mi.ScalarTransform4f(
                         ).scale([20 * extent, 20 * extent, 1.0]),
                         "bsdf": {"type": "diffuse", "reflectance": {
                             "type": "rgb", "value": linear_rgb(GROUND_COLOUR)}}}
    return out


def build_scene(mi, sf, settings: Settings, folder: str, orthographic_half=None,
                mask: bool = False):
    """The loaded Mitsuba scene of yarn-model file ``sf``: curves (written to ``folder``),
    material, light, ground, camera. ``mask``: yarns only, no light, a one-bounce tracer with
    an alpha channel (yarn coverage; depth 1 leaves alpha 0)."""
    cam = camera_for(sf, settings)
    shift = cam.target.copy()              # centred on the target: float32 keeps more digits
    cam = Camera(cam.origin - shift, cam.target - shift, cam.up, cam.fov)
    bounds = yarn_bounds(sf) - shift
    from stitchmesh.render import AXES

    up = np.asarray(AXES[settings.up], np.float64)   # the scene's up (top views: not cam.up)
    d = {"type": "scene", "sensor": sensor(mi, cam, settings, orthographic_half,
                                           "rgba" if mask else "rgb")}
    if mask:
        d["integrator"] = {"type": "path", "max_depth": 2, "hide_emitters": True}
    else:
        d["integrator"] = {"type": "path", "max_depth": settings.max_depth}
        d.update(lights_and_ground(mi, bounds, cam, up, settings.ground))
    for k, (path, rgb) in enumerate(curve_files(folder, yarn_pieces(sf.yarns, settings, shift),
                                                settings)):
        d[f"yarns{k}"] = {"type": "bsplinecurve", "filename": path, "bsdf": yarn_bsdf(rgb)}
    return mi.load_dict(d)


def render_image(mi, scene, settings: Settings, label: str = "") -> np.ndarray:
    """(height, width, channels) linear radiance: settings.spp samples per pixel, rendered in
    passes whose seeds derive from settings.seed, averaged; a progress line on stderr
    (logging) after each of up to PASSES groups of passes. Bit-identical for the same seed:
    the box pixel filter keeps Mitsuba's image blocks from overlapping (scalar_rgb's threads
    would add the overlaps in varying order), and a JIT variant (llvm_ad_rgb) renders 1 spp
    per pass, so no two samples meet in one pixel's atomic add."""
    jit = not mi.variant().startswith("scalar")
    passes = settings.spp if jit else max(1, min(PASSES, settings.spp))
    per = [settings.spp // passes + (1 if k < settings.spp % passes else 0) for k in range(passes)]
    report = {int(np.ceil(g * passes / PASSES)) - 1 for g in range(1, PASSES + 1)}
    total = np.zeros(0)
    start = time.monotonic()
    for k, spp in enumerate(per):
        seed = (settings.seed * 65537 + k) % 2 ** 32
        img = np.array(mi.render(scene, seed=seed, spp=spp), np.float64)
        total = img * spp if k == 0 else total + img * spp
        if k in report:
            done = sum(per[:k + 1])
            spent = time.monotonic() - start
            log.info("mitsuba%s: %d/%d spp, %.1f s, %.0f s left", label, done, settings.spp,
                     spent, spent * (settings.spp - done) / done)
    return total / settings.spp


def to_srgb8(img: np.ndarray) -> np.ndarray:
    """(h, w, 3) linear radiance -> sRGB uint8 (clipped at 1)."""
    c = np.clip(img[..., :3], 0.0, 1.0)
    s = np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)
    return np.round(s * 255).astype(np.uint8)


def write_png(output: str, img: np.ndarray) -> None:
    """Write a linear image (h, w, 3) as an sRGB PNG, atomically."""
    import io

    from PIL import Image

    from stitchmesh.formats.atomic import write_bytes

    buf = io.BytesIO()
    Image.fromarray(to_srgb8(img)).save(buf, format="PNG")
    write_bytes(output, buf.getbuffer())


def write_exr(mi, output: str, img: np.ndarray) -> None:
    """Write the linear image as OpenEXR (float32), through a temporary name in its folder."""
    folder = os.path.dirname(os.path.abspath(output))
    fd, tmp = tempfile.mkstemp(suffix=".exr", dir=folder)
    os.close(fd)
    try:
        mi.Bitmap(np.ascontiguousarray(img[..., :3], np.float32)).write(tmp)
        os.replace(tmp, output)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def render(path: str, output: str, settings: Settings, exr: str | None = None) -> str:
    """Path-trace yarn-model file ``path`` to PNG ``output`` (and linear EXR ``exr``); returns
    ``output``. A file without yarns is a ConfigError."""
    from stitchmesh.catalog import read_checked

    mi = load_mitsuba()
    sf = read_checked(path)
    if sf.yarns is None:
        raise ConfigError(f"--engine mitsuba draws yarns; this {sf.kind} file has none",
                          path=path, element="--engine", fix="render a yarn-model file")
    log.info("mitsuba %s: %d yarns, %d control points, %d x %d, %d spp", mi.variant(),
             sf.yarns.n_yarns, len(sf.yarns.point_position), settings.width, settings.height,
             settings.spp)
    with tempfile.TemporaryDirectory(prefix="stitchmesh-mitsuba-") as folder:
        scene = build_scene(mi, sf, settings, folder)
        img = render_image(mi, scene, settings)
    write_png(output, img)
    if exr:
        write_exr(mi, exr, img)
    return output


def coverage(mi, sf, settings: Settings, folder: str, orthographic_half=None) -> np.ndarray:
    """(height, width) fraction of each pixel the yarns cover (0-1), from a yarns-only scene
    (build_scene's ``mask``) at settings.spp."""
    scene = build_scene(mi, sf, settings, folder, orthographic_half, mask=True)
    return render_image(mi, scene, settings, " coverage")[..., 3]
