"""Yarn models of stitch types (paper 4, 4.1 to 4.3; Fig. 3 to 6), generated from the catalog.

A model is drawn in the face's unit square (u along the course, left to right seen from the
front; v along the wale, bottom to top; z along the surface normal in yarn radii, front
positive) as *strands*: yarn paths from one edge crossing (a *port*) to another. Ports:

- ``("bottom", i, c)``: crossing c (0 left, 1 right) of bottom course edge i, at
  u = (i + 0.25 + 0.5 c) / b, v = 0; ``("top", j, c)`` likewise on top edge j (v = 1);
- ``("left",)`` / ``("right",)``: the one crossing of each wale edge (v = wale fraction).

Each bottom edge brings the *head* of a loop of the face below (a strand from its left to its
right crossing); the row yarn enters at the left wale edge, makes one loop through each top edge
(up through its left crossing, down through its right one) and leaves at the right wale edge.
Strands are cut into *pieces* at inner nodes (the sinkers between loops, a bind-off's cap).

The over/under order at every crossing, seen along the normal, follows from the stitch type: a
k loop is pulled through the heads below it from the back to the front, a p loop from the front
to the back, a y loop lies in front of them; decreases stack their heads in the catalog's
stacking order (first in front); twist +1 (-1) crosses the loop's left leg over (under) its
right one. The z offsets follow from that order (assign_offsets): the smoothest offsets that
are 0 at every edge crossing and keep the over strand 2 CROSSING_LIFT radii above the under one
wherever two strands cross.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stitchmesh.catalog import StitchType
from stitchmesh.errors import ConfigError

CROSSING_LIFT = 1.5              # |z| at a crossing, yarn radii: the two yarns 3 radii apart
WALE_FRACTION = 0.15             # wale crossing: fraction of the wale edge from its bottom end
WALE_FRACTION_NO_BOTTOM = 0.35   # ... on a face without bottom edges (its wale edges meet below)
COURSE_FRACTIONS = (0.25, 0.75)  # the two crossings of a course edge, left to right
SAMPLES = 12                     # curve samples per control-point interval (crossing search)
TILE_WEIGHT = 10.0               # how hard a model's joined ports are pulled to one offset
MAX_STRANDS = 32                 # a hand model's strands at most (checked before any work)
MAX_STRAND_POINTS = 64           # interior points of one hand-made strand at most
CAP_HEIGHT = 0.95                # bind-off: the loop turns inside the face, below its top

# Templates in a unit column, after the closed-form stockinette of K. Crane (plain-knit-yarn),
# reshaped so that every edge crossing lies on the surface. Interior points only.
_RIGHT_LEG = np.array([[0.66, 0.70], [0.64, 0.42], [0.76, 0.24]])      # (0.75, 1) -> sinker
_TWIST_RIGHT_LEG = np.array([[0.47, 0.86], [0.64, 0.68], [0.64, 0.42], [0.76, 0.24]])
_HEAD = np.array([[0.16, 0.30], [0.14, 0.58], [0.27, 0.80], [0.5, 0.87], [0.73, 0.80],
                  [0.86, 0.58], [0.84, 0.30]])                       # (0.25, 0) -> (0.75, 0)

PORT_NAMES = ("left", "right", "bottom", "top")


@dataclass(frozen=True)
class Crossing:
    """Strand ``over`` passes over strand ``under`` (seen from the front) at point (u, v) of
    the reference face (reference_polygon: the unit square, or its triangle for a shape with
    no bottom or no top edges), where the embedded curves cross."""

    over: int
    under: int
    u: float
    v: float


@dataclass
class Strand:
    """A yarn path through the face from port ``start`` to port ``end``.

    points: (n, 2) float64 unit-square polyline, ports included; z: (n,) float64 normal offsets
    in yarn radii (0 at the ports); inner: (n,) int64 inner-node id at each point (-1 none);
    loop: (n,) int64 top loop of each point (-1 for heads); ascending: (n,) bool (row yarn
    points on the sinker side of their loop's left crossing); role: "head" or "row"."""

    start: tuple
    end: tuple
    points: np.ndarray
    role: str
    loop: np.ndarray
    ascending: np.ndarray
    inner: np.ndarray
    z: np.ndarray | None = None


@dataclass
class YarnModel:
    """The yarn model of one stitch type on one face shape (bottom b, top t course edges)."""

    name: str
    bottom: int
    top: int
    strands: list[Strand]
    crossings: list[Crossing]
    wale_fraction: float
    generated: bool = True

    def pieces(self):
        """(start port, end port, interior points (n, 2), interior z (n,), strand index) of
        every piece: the strands cut at their inner nodes (("inner", id) ports)."""
        out = []
        for s_idx, s in enumerate(self.strands):
            cuts = [0, *[k for k in range(1, len(s.points) - 1) if s.inner[k] >= 0],
                    len(s.points) - 1]
            for a, b in zip(cuts[:-1], cuts[1:]):
                start = s.start if a == 0 else ("inner", int(s.inner[a]))
                end = s.end if b == len(s.points) - 1 else ("inner", int(s.inner[b]))
                out.append((start, end, s.points[a + 1:b], s.z[a + 1:b], s_idx))
        return out

    def port_offsets(self) -> dict[tuple, float]:
        """port -> the normal offset (yarn radii) this model prefers at that edge crossing."""
        out = {}
        for s in self.strands:
            out[s.start] = float(s.z[0])
            out[s.end] = float(s.z[-1])
        return out

    def inner_nodes(self) -> dict[int, tuple[np.ndarray, float]]:
        """inner-node id -> (unit-square point (2,), z)."""
        out = {}
        for s in self.strands:
            for k in np.flatnonzero(s.inner >= 0):
                out[int(s.inner[k])] = (s.points[k], float(s.z[k]))
        return out


def port_position(port: tuple, bottom: int, top: int) -> np.ndarray:
    """(2,) unit-square place of an edge port of a face of shape (bottom, top)."""
    if port[0] == "bottom":
        return np.array([(port[1] + COURSE_FRACTIONS[port[2]]) / max(bottom, 1), 0.0])
    if port[0] == "top":
        return np.array([(port[1] + COURSE_FRACTIONS[port[2]]) / max(top, 1), 1.0])
    return np.array([0.0 if port[0] == "left" else 1.0,
                     WALE_FRACTION_NO_BOTTOM if bottom == 0 else WALE_FRACTION])


def reference_polygon(bottom: int, top: int) -> np.ndarray:
    """(b + t + 2, 2) corners of the reference face of a shape in canonical corner order:
    bottom corners left to right, then top corners right to left; a side without course edges
    is one apex corner in its middle."""
    low = [(k / bottom, 0.0) for k in range(bottom + 1)] if bottom else [(0.5, 0.0)]
    high = [(1.0 - k / top, 1.0) for k in range(top + 1)] if top else [(0.5, 1.0)]
    return np.array(low + high)


def square_to_reference(uv: np.ndarray, bottom: int, top: int) -> np.ndarray:
    """(n, 2) unit-square points mapped into the reference face: a side without course edges
    collapses to its apex (the face is a triangle)."""
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    u, v = uv[:, 0], uv[:, 1]
    if top == 0:
        return np.stack([0.5 + (u - 0.5) * (1.0 - v), v], axis=1)
    if bottom == 0:
        return np.stack([0.5 + (u - 0.5) * v, v], axis=1)
    return uv.copy()


def _room(uv: np.ndarray, bottom: int, top: int) -> np.ndarray:
    """Interior points of a triangle's model moved away from its apex, where it has no room."""
    out = uv.copy()
    if top == 0:
        out[:, 1] *= 0.62
    elif bottom == 0:
        out[:, 1] = 0.3 + 0.7 * out[:, 1]
    return out


def _smoothstep(x):
    s = np.clip(x, 0.0, 1.0)
    return s * s * (3 - 2 * s)


def _head_points(i: int, bottom: int, span: tuple[float, float], rank: int,
                 scale: float) -> np.ndarray:
    """Interior points of the head of bottom edge i: feet on the edge, arch over the columns
    ``span`` of the loops pulled through it; rank: its place in the stack (0 outermost)."""
    pts = _HEAD.copy()
    inset = 0.08 * rank * (span[1] - span[0])
    lo, hi = span[0] + inset, span[1] - inset
    foot = (i + pts[:, 0]) / bottom
    arch = lo + pts[:, 0] * (hi - lo)
    beta = _smoothstep((pts[:, 1] - 0.15) / 0.4)   # up from the feet first, then over
    pts[:, 0] = (1 - beta) * foot + beta * arch
    pts[:, 1] *= scale * (1.0 - 0.1 * rank)
    return pts


def _into_hole(x: np.ndarray, v: np.ndarray, hole, weight: float = 1.0) -> np.ndarray:
    """Gather the lower parts of the loops pulled through one head into its hole: ``hole`` =
    (hole left, hole right, columns left, columns right) maps the columns onto the hole."""
    if hole is None:
        return x
    h0, h1, a0, a1 = hole
    gathered = h0 + (x - a0) / (a1 - a0) * (h1 - h0)
    gamma = weight * (1.0 - _smoothstep((v - 0.6) / 0.4))
    return (1 - gamma) * x + gamma * gathered


def _leg_points(j: int, loops: int, side: str, twisted: bool, cap: bool, hole=None) -> np.ndarray:
    """Interior points of loop j's left leg (sinker -> top) or right leg (top -> sinker)."""
    pts = (_TWIST_RIGHT_LEG if twisted else _RIGHT_LEG).copy()
    if side == "left":
        pts = pts[::-1].copy()
        pts[:, 0] = 1.0 - pts[:, 0]
    pts[:, 0] = _into_hole((j + pts[:, 0]) / loops, pts[:, 1], hole)
    if cap:
        pts[:, 1] = np.minimum(pts[:, 1], CAP_HEIGHT - 0.08)
    return pts


def _through(heads: int, loops: int, actions: str, decrease: bool = False) -> list[set[int]]:
    """For each top loop, the heads it is pulled through (those whose columns overlap its);
    a decrease's one pulled loop beside yarn-overs (``d12yk``: k2tog, yo) takes every head."""
    pulled = [j for j in range(loops) if actions[j] != "y"]
    if decrease and heads > 1 and len(pulled) == 1:
        return [set(range(heads)) if j == pulled[0] else set() for j in range(loops)]
    out = []
    for j in range(loops):
        if actions[j] == "y" or heads == 0:
            out.append(set())
            continue
        a0, a1 = j / loops, (j + 1) / loops
        out.append({i for i in range(heads)
                    if min(a1, (i + 1) / heads) - max(a0, i / heads) > 1e-9})
    return out


def generated_model(st: StitchType, bottom: int, top: int) -> YarnModel:
    """The model of ``st`` on shape (bottom, top), from its actions, stack and twists.

    cast-on is y_1 on every top loop without heads (paper 4.3: its bottom edges are ignored);
    bind-off pulls the row yarn through every head as a knit and turns it inside the face."""
    if not st.fits(bottom, top):
        raise ConfigError(f"stitch type {st.name!r} does not fit a {bottom}-{top} face",
                          path=st.source or None, element=f"stitch {st.name}",
                          fix=f"its shapes are {', '.join(f'{b}-{t}' for b, t in st.shapes)}")
    if st.name == "cast-on":
        actions, twists, heads, cap = "y" * top, (1,) * top, 0, False
    elif st.name == "bind-off":
        actions, twists, heads, cap = "k", (0,), bottom, True
    else:
        if len(st.actions) != top or top == 0:
            raise ConfigError(f"stitch type {st.name!r} has no yarn model for a {bottom}-{top} "
                              "face: it names no actions (k, p or y per top loop) and has no "
                              "yarn table", path=st.source or None, element=f"stitch {st.name}",
                              fix="give it actions = \"...\" (one per top course edge) or a "
                                  "yarn table (stitch_types/README.md)")
        actions, twists, heads, cap = st.actions, st.twists, bottom, False
    loops = len(actions)
    through = _through(heads, loops, actions, decrease=bool(st.stack))
    twisted = [bool(twists[j]) if j < len(twists) else False for j in range(loops)]
    strands: list[Strand] = []
    order = (list(st.stack) if st.stack and len(st.stack) == heads
             else list(range(1, heads + 1)))
    rank = {i - 1: r for r, i in enumerate(order)}
    head_scale = 0.8 if any(twisted) else (0.9 if cap else 1.0)
    head_index = {}
    for i in range(heads):
        users = [j for j in range(loops) if i in through[j]]
        span = ((min(users) / loops, (max(users) + 1) / loops) if users
                else (i / heads, (i + 1) / heads))
        pts = _head_points(i, heads, span, rank[i], head_scale if users else 0.6)
        head_index[i] = len(strands)
        strands.append(_make_strand(pts, ("bottom", i, 0), ("bottom", i, 1), bottom, top,
                                    "head", np.full(len(pts), -1), np.zeros(len(pts), bool),
                                    np.full(len(pts), -1)))
    holes = [None] * loops
    if heads == 1 and loops > 1:                 # an increase: its loops share one hole
        users = [j for j in range(loops) if through[j]]
        if users:
            a0, a1 = min(users) / loops, (max(users) + 1) / loops
            w = a1 - a0              # the head's hole at mid height (its arch over these columns)
            holes = [(a0 + 0.2 * w, a0 + 0.8 * w, a0, a1) if through[j] else None
                     for j in range(loops)]
    row_index = _row_strands(strands, loops, twisted, cap, bottom, top, holes)
    model = YarnModel(st.name, bottom, top, strands, [],
                      WALE_FRACTION_NO_BOTTOM if bottom == 0 else WALE_FRACTION)
    model.crossings = _declare(model, head_index, row_index, through, actions, twists, rank)
    assign_offsets(model)
    return model


def _row_strands(strands: list[Strand], loops: int, twisted: list[bool], cap: bool,
                 bottom: int, top: int, holes: list) -> list[int]:
    """Append the row yarn's strands: left wale -> loop 0 up ... loop t-1 down -> right wale,
    split where it leaves through a top edge; returns their indices."""
    pieces = []        # (points, loop, ascending, inner) runs along the row yarn
    cut_ports = []     # the top ports where the row yarn leaves the face, in order
    if loops == 0:
        pieces.append((np.array([[0.5, 0.45]]), -1, False, -1))
    for j in range(loops):
        lp = _leg_points(j, loops, "left", twisted[j], cap, holes[j])
        rp = _leg_points(j, loops, "right", twisted[j], cap, holes[j])
        pieces.append((lp, j, True, -1))
        left_c, right_c = (1, 0) if twisted[j] else (0, 1)
        if cap:
            a, b = (port_position(("top", j, c), bottom, loops)[0] for c in (0, 1))
            pieces.append((np.array([[a, CAP_HEIGHT]]), j, True, 100 + 2 * j))
            pieces.append((np.array([[0.5 * (a + b), CAP_HEIGHT + 0.03]]), j, False, -1))
            pieces.append((np.array([[b, CAP_HEIGHT]]), j, False, 101 + 2 * j))
        else:
            pieces.append((None, j, None, ("top", j, left_c)))
            pieces.append((None, j, None, ("top", j, right_c)))
            cut_ports.append(j)
        pieces.append((rp, j, False, -1))
        if j < loops - 1:
            x = np.array([(j + 1) / loops])
            pair = [h for h in (holes[j], holes[j + 1]) if h is not None]
            if pair:
                x = _into_hole(x, np.array([WALE_FRACTION]), pair[0], len(pair) / 2)
            pieces.append((np.array([[x[0], WALE_FRACTION]]), j, False, 2 * j))
    out = []
    start = ("left",)
    pts, lp_, asc, inn = [], [], [], []

    def close(end):
        p = np.concatenate(pts) if pts else np.zeros((0, 2))
        out.append(len(strands))
        strands.append(_make_strand(p, start, end, bottom, top, "row", np.array(lp_, np.int64),
                                    np.array(asc, bool), np.array(inn, np.int64)))

    k = 0
    while k < len(pieces):
        p, j, a, inner = pieces[k]
        if p is None:                    # leaves through a top edge, comes back through it
            close(inner)
            start = pieces[k + 1][3]
            pts, lp_, asc, inn = [], [], [], []
            k += 2
            continue
        pts.append(p)
        lp_ += [j] * len(p)
        asc += [a] * len(p)
        inn += [inner] * len(p) if isinstance(inner, int) else [-1] * len(p)
        k += 1
    close(("right",))
    return out


def _make_strand(interior, start, end, bottom, top, role, loop, ascending, inner) -> Strand:
    interior = _room(np.asarray(interior, dtype=np.float64).reshape(-1, 2), bottom, top)
    a, b = port_position(start, bottom, top), port_position(end, bottom, top)
    first_loop = loop[0] if len(loop) else -1
    last_loop = loop[-1] if len(loop) else -1
    return Strand(start, end, np.concatenate([a[None], interior, b[None]]), role,
                  np.concatenate([[first_loop], loop, [last_loop]]).astype(np.int64),
                  np.concatenate([[start[0] == "left"], ascending, [end[0] == "top"]]).astype(bool),
                  np.concatenate([[-1], inner, [-1]]).astype(np.int64))


def sample_polyline(poly: np.ndarray, per: int = SAMPLES) -> tuple[np.ndarray, np.ndarray]:
    """(samples (S, d), parameter (S,)) of a uniform Catmull-Rom curve through every point of
    ``poly`` (end tangents by reflection); parameter = point index + t."""
    p = np.concatenate([2 * poly[:1] - poly[1:2], poly, 2 * poly[-1:] - poly[-2:-1]])
    n = len(poly)
    seg = np.repeat(np.arange(n - 1), per)
    t = np.tile(np.arange(per) / per, n - 1)
    seg, t = np.append(seg, n - 2), np.append(t, 1.0)
    p0, p1, p2, p3 = p[seg], p[seg + 1], p[seg + 2], p[seg + 3]
    tt = t[:, None]
    out = 0.5 * (2 * p1 + (p2 - p0) * tt + (2 * p0 - 5 * p1 + 4 * p2 - p3) * tt ** 2
                 + (3 * p1 - p0 - 3 * p2 + p3) * tt ** 3)
    return out, seg + t


def polyline_crossings(a: np.ndarray, b: np.ndarray) -> list[tuple[float, float, np.ndarray]]:
    """Proper crossings of two 2-D polylines: (parameter along a, parameter along b, point),
    parameters in segment units (segment index + fraction)."""
    a0, da = a[:-1], np.diff(a, axis=0)
    b0, db = b[:-1], np.diff(b, axis=0)
    den = da[:, None, 0] * db[None, :, 1] - da[:, None, 1] * db[None, :, 0]
    rel = b0[None, :, :] - a0[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (rel[..., 0] * db[None, :, 1] - rel[..., 1] * db[None, :, 0]) / den
        t = (rel[..., 0] * da[:, None, 1] - rel[..., 1] * da[:, None, 0]) / den
    hit = (np.abs(den) > 1e-14) & (s > 1e-9) & (s <= 1) & (t > 1e-9) & (t <= 1)
    i, j = np.nonzero(hit)
    return [(i[k] + s[i[k], j[k]], j[k] + t[i[k], j[k]], a0[i[k]] + s[i[k], j[k]] * da[i[k]])
            for k in range(len(i))]


def point_in_polygon(poly: np.ndarray, pt: np.ndarray) -> bool:
    """Even-odd rule."""
    xs, ys = poly[:, 0], poly[:, 1]
    xn, yn = np.roll(xs, -1), np.roll(ys, -1)
    cond = (ys > pt[1]) != (yn > pt[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = xs + (pt[1] - ys) * (xn - xs) / (yn - ys)
    return bool(np.count_nonzero(cond & (pt[0] < xint)) % 2)


def _label(strand: Strand, param: float) -> tuple[int, bool]:
    """(loop, ascending) of the control-point interval a sample parameter lies in: the
    interval's end point where that is ascending (the next loop's leg), else its start."""
    k = min(int(np.floor(param)), len(strand.points) - 2)
    end = k + 1
    if strand.ascending[end] and strand.loop[end] >= 0:
        return int(strand.loop[end]), True
    return int(strand.loop[k]), bool(strand.ascending[k])


def _over(action: str, ascending: bool, entering: bool) -> bool:
    """Is the leg over the head where it enters (leaves) the head's hole? A knit loop is pulled
    from the back to the front: going up it enters from behind and leaves in front."""
    knit_over = entering != ascending
    return knit_over if action == "k" else not knit_over


def _declare(model: YarnModel, head_index, row_index, through, actions, twists, rank):
    """The over/under order at every crossing of the model's strands, from the stitch type;
    crossings are found on the curves through the points mapped into the reference face."""
    geo = [sample_polyline(square_to_reference(s.points, model.bottom, model.top))
           for s in model.strands]
    out: list[Crossing] = []

    def add(over_strand, under_strand, p):
        out.append(Crossing(over_strand, under_strand, float(p[0]), float(p[1])))

    heads = sorted(head_index)
    for x in range(len(heads)):
        for y in range(x + 1, len(heads)):
            a, b = head_index[heads[x]], head_index[heads[y]]
            front, back = (a, b) if rank[heads[x]] < rank[heads[y]] else (b, a)
            for _, _, p in polyline_crossings(geo[front][0], geo[back][0]):
                add(front, back, p)
    for i, h in head_index.items():
        hole = geo[h][0]                 # closed by the bottom edge between the feet
        for r in row_index:
            samples, param = geo[r]
            hits = sorted(polyline_crossings(samples, hole), key=lambda c: c[0])
            labelled = []
            for sa, _, p in hits:
                nxt = samples[min(int(np.floor(sa)) + 1, len(samples) - 1)]
                labelled.append((point_in_polygon(hole, nxt),
                                 _label(model.strands[r], param[min(int(np.floor(sa)), len(param) - 1)]), p))
            k = 0
            while k < len(labelled):
                entering, (j, asc), p = labelled[k]
                if entering and k + 1 < len(labelled):
                    _, (j2, asc2), p2 = labelled[k + 1]
                    in1 = j >= 0 and i in through[j]
                    in2 = j2 >= 0 and i in through[j2]
                    if in1 and in2:
                        o1, o2 = _over(actions[j], asc, True), _over(actions[j2], asc2, False)
                    elif in1:
                        o1, o2 = _over(actions[j], asc, True), _over(actions[j], asc, False)
                    elif in2:
                        o1, o2 = _over(actions[j2], asc2, True), _over(actions[j2], asc2, False)
                    else:
                        o1 = o2 = True
                    for o, q in ((o1, p), (o2, p2)):
                        add(r, h, q) if o else add(h, r, q)
                    k += 2
                    continue
                in1 = j >= 0 and i in through[j]
                o = _over(actions[j], asc, entering) if in1 else True
                add(r, h, p) if o else add(h, r, p)
                k += 1
    for x in range(len(row_index)):
        for y in range(x + 1, len(row_index)):
            a, b = row_index[x], row_index[y]
            for sa, sb, p in polyline_crossings(geo[a][0], geo[b][0]):
                ja, asc_a = _label(model.strands[a], geo[a][1][int(np.floor(sa))])
                jb, asc_b = _label(model.strands[b], geo[b][1][int(np.floor(sb))])
                if ja != jb or asc_a == asc_b or not twists[ja]:
                    raise ValueError(f"model {model.name} {model.bottom}-{model.top}: strands "
                                     f"{a} and {b} cross at ({p[0]:.3f}, {p[1]:.3f}) where no "
                                     "stitch rule orders them")
                left_over = twists[ja] > 0
                a_over = asc_a == left_over
                add(a, b, p) if a_over else add(b, a, p)
    return out


def _catmull_rom_row(n: int, param: float) -> tuple[np.ndarray, np.ndarray]:
    """(indices (4,), weights (4,)) giving a strand's value at ``param`` (interval + t) from
    its n point values, the end tangents reflected as sample_polyline does them."""
    seg = min(int(np.floor(param)), n - 2)
    t = param - seg
    basis = 0.5 * np.array([-t + 2 * t * t - t ** 3, 2 - 5 * t * t + 3 * t ** 3,
                            t + 4 * t * t - 3 * t ** 3, -t * t + t ** 3])
    idx, w = [], []
    for j, k in enumerate(range(seg - 1, seg + 3)):
        if k < 0:                       # reflected: 2 P[0] - P[1]
            idx += [0, 1]
            w += [2 * basis[j], -basis[j]]
        elif k > n - 1:                 # 2 P[n-1] - P[n-2]
            idx += [n - 1, n - 2]
            w += [2 * basis[j], -basis[j]]
        else:
            idx.append(k)
            w.append(basis[j])
    return np.array(idx), np.array(w)


def assign_offsets(model: YarnModel, lift: float = CROSSING_LIFT) -> None:
    """Set every strand's z (yarn radii) from the declared crossings: the smoothest offsets
    (least squared second differences, plus a small pull to 0) that keep the values a hand
    model gives and put the over strand at least 2 lift above the under one where the curves
    cross. The z at a port is the model's preference there: the edge's node takes the mean of
    its two faces' preferences (kernel). A small quadratic programme per model (SLSQP); a model whose
    crossings cannot all be ordered so raises ValueError. BLAS runs on one thread here: SLSQP's
    result depends on OpenBLAS's thread count in the last bits (docs/DETERMINISM.md)."""
    import scipy.optimize  # noqa: F401  (loads scipy's OpenBLAS before it is held)

    from stitchmesh.numerics.threads import single_blas_thread

    with single_blas_thread():
        _assign_offsets(model, lift)


def _assign_offsets(model: YarnModel, lift: float) -> None:
    """assign_offsets, on whatever BLAS threads the caller left."""
    from scipy.optimize import minimize

    strands = model.strands
    ref = [square_to_reference(s.points, model.bottom, model.top) for s in strands]
    geo = [sample_polyline(r) for r in ref]
    n_pts = [len(s.points) for s in strands]
    base = np.concatenate([[0], np.cumsum(n_pts)])
    total = int(base[-1])

    def row(strand: int, param: float) -> np.ndarray:
        idx, w = _catmull_rom_row(n_pts[strand], param)
        out = np.zeros(total)
        np.add.at(out, base[strand] + idx, w)
        return out

    rows = []
    for c in model.crossings:
        pars = []
        for idx in (c.over, c.under):
            samples, param = geo[idx]
            pars.append(float(param[int(np.argmin(np.hypot(samples[:, 0] - c.u,
                                                           samples[:, 1] - c.v)))]))
        rows.append(row(c.over, pars[0]) - row(c.under, pars[1]))
    A = np.array(rows) if rows else np.zeros((0, total))
    # second differences along each strand, ports included
    diff = []
    for k, n in enumerate(n_pts):
        for j in range(1, n - 1):
            r = np.zeros(total)
            r[base[k] + j - 1], r[base[k] + j], r[base[k] + j + 1] = 1.0, -2.0, 1.0
            diff.append(r)
    # tiled by itself, the model meets its own copies: its right port joins its left one (and
    # with as many top edges as bottom ones, top edge j's crossings join bottom edge j's), so
    # those ports agree and the yarn bends smoothly through them
    where = {}
    for k, s in enumerate(strands):
        where[s.start] = (base[k], base[k] + 1)
        where[s.end] = (base[k + 1] - 1, base[k + 1] - 2)
    links = [(("right",), ("left",))]
    if model.bottom == model.top:
        links += [(("top", j, c), ("bottom", j, c)) for j in range(model.top) for c in (0, 1)]
    for a_port, b_port in links:
        if a_port in where and b_port in where:
            (a, a_in), (b, b_in) = where[a_port], where[b_port]
            r = np.zeros(total)
            r[a_in], r[a], r[b_in] = 1.0, -2.0, 1.0
            diff.append(r)
            e = np.zeros(total)
            e[a], e[b] = TILE_WEIGHT, -TILE_WEIGHT        # a stiff pull, not a constraint
            diff.append(e)
    D = np.array(diff) if diff else np.zeros((0, total))
    Q = D.T @ D + 0.02 * np.eye(total)
    fixed = np.zeros(total, bool)
    value = np.zeros(total)
    for k, s in enumerate(strands):
        if s.z is not None:
            given = ~np.isnan(s.z)
            fixed[base[k]:base[k + 1]] |= given
            value[base[k]:base[k + 1]][given] = s.z[given]
    free = np.flatnonzero(~fixed)
    x0 = np.zeros(len(free))
    if len(A) and len(free):
        Af, b_need = A[:, free], 2 * lift - A[:, fixed] @ value[fixed]
        Qf = Q[np.ix_(free, free)]
        q = Q[np.ix_(free, np.flatnonzero(fixed))] @ value[fixed]
        x0 = np.linalg.lstsq(Af, b_need, rcond=None)[0]
        constraints = [{"type": "ineq", "fun": lambda x: Af @ x - b_need, "jac": lambda x: Af}]
        objective = (lambda x: x @ Qf @ x + 2 * q @ x, lambda x: 2 * (Qf @ x + q))
        res = minimize(objective[0], x0, jac=objective[1], constraints=constraints,
                       method="SLSQP", options={"maxiter": 500, "ftol": 1e-10})
        if (Af @ res.x - b_need).min() < -1e-6:     # SLSQP stalled: the interior-point method
            from scipy.optimize import LinearConstraint

            res = minimize(objective[0], x0, jac=objective[1], method="trust-constr",
                           constraints=[LinearConstraint(Af, b_need, np.inf)],
                           options={"maxiter": 2000, "gtol": 1e-9})
        if (Af @ res.x - b_need).min() < -1e-6:
            raise ValueError(f"the crossings of the yarn model of {model.name} "
                             f"({model.bottom}-{model.top}) cannot all be ordered as declared "
                             f"({res.message})")
        x0 = res.x
    value[free] = x0
    for k, s in enumerate(strands):
        s.z = value[base[k]:base[k + 1]].copy()


# ---- hand-written models (a stitch type's ``yarn`` table) -----------------------------------

def parse_port(text, bottom: int, top: int, where: str, path: str | None) -> tuple:
    """"left", "right", "bottomI.left|right", "topJ.left|right" -> a port tuple."""
    import re

    m = re.fullmatch(r"(left|right)|(bottom|top)(\d)\.(left|right)", str(text))
    if not m:
        raise ConfigError(f"port {text!r} is not left, right, bottomI.left/right or "
                          "topJ.left/right", path=path, element=where,
                          fix="write e.g. from = \"bottom0.left\"")
    if m.group(1):
        return (m.group(1),)
    side, idx = m.group(2), int(m.group(3))
    if idx >= (bottom if side == "bottom" else top):
        raise ConfigError(f"port {text!r}: the face has {bottom if side == 'bottom' else top} "
                          f"{side} edge(s)", path=path, element=where,
                          fix=f"number {side} edges from 0, left to right")
    return (side, idx, 0 if m.group(4) == "left" else 1)


def hand_model(st: StitchType, bottom: int, top: int) -> YarnModel:
    """The model a stitch type's ``yarn`` table writes by hand (stitch_types/README.md):
    strands = [{ from, to, points = [[u, v] or [u, v, z], ...] }, ...] and
    over = [[a, b], ...] (strand a passes over strand b wherever they cross)."""
    table = st.yarn
    path = st.source or None
    where = f"stitch {st.name} yarn"
    unknown = set(table) - {"strands", "over"}
    if unknown:
        raise ConfigError(f"unknown key(s) {sorted(unknown)} in the yarn table", path=path,
                          element=where, fix="a yarn table holds strands and over")
    strands_in = table.get("strands")
    if not isinstance(strands_in, list) or not strands_in:
        raise ConfigError("a yarn table needs strands = [{ from, to, points }, ...]", path=path,
                          element=where, fix="see stitch_types/README.md")
    if len(strands_in) > MAX_STRANDS:
        raise ConfigError(f"{len(strands_in)} strands; a yarn model has at most {MAX_STRANDS}",
                          path=path, element=f"{where}.strands", fix="draw fewer strands")
    strands = []
    for k, item in enumerate(strands_in):
        w = f"{where}.strands[{k}]"
        if not isinstance(item, dict) or set(item) - {"from", "to", "points", "role"}:
            raise ConfigError("a strand is a table of from, to, points (and role)", path=path,
                              element=w, fix="write { from = \"left\", to = \"right\", points = [[0.5, 0.5]] }")
        start = parse_port(item.get("from"), bottom, top, f"{w}.from", path)
        end = parse_port(item.get("to"), bottom, top, f"{w}.to", path)
        pts = item.get("points", [])
        if isinstance(pts, list) and len(pts) > MAX_STRAND_POINTS:
            raise ConfigError(f"{len(pts)} points; a strand has at most {MAX_STRAND_POINTS}",
                              path=path, element=f"{w}.points", fix="use fewer points")
        if not (isinstance(pts, list) and pts and all(
                isinstance(p, list) and len(p) in (2, 3)
                and all(isinstance(x, (int, float)) and not isinstance(x, bool) and np.isfinite(x)
                        for x in p) for p in pts)):
            raise ConfigError("points must be a list of [u, v] or [u, v, z] numbers", path=path,
                              element=f"{w}.points", fix="write points = [[0.3, 0.5], [0.7, 0.5, 1.0]]")
        uv = np.array([p[:2] for p in pts], dtype=np.float64)
        if (uv < -0.5).any() or (uv > 1.5).any():
            raise ConfigError("points lie far outside the face's unit square", path=path,
                              element=f"{w}.points", fix="give u and v from 0 to 1")
        z = np.array([p[2] if len(p) == 3 else np.nan for p in pts], dtype=np.float64)
        role = item.get("role", "row")
        if role not in ("row", "head"):
            raise ConfigError(f"role {role!r} is not row or head", path=path,
                              element=f"{w}.role", fix="write role = \"head\" for a loop from below")
        n = len(uv)
        ref = np.concatenate([port_position(start, bottom, top)[None], uv,
                              port_position(end, bottom, top)[None]])
        s = Strand(start, end, ref, str(role), np.zeros(n + 2, np.int64), np.zeros(n + 2, bool),
                   np.full(n + 2, -1, np.int64), np.concatenate([[0.0], z, [0.0]]))
        strands.append(s)
    over = table.get("over", [])
    ok = isinstance(over, list) and all(
        isinstance(p, list) and len(p) in (2, 3)
        and all(isinstance(x, int) and not isinstance(x, bool) for x in p)
        and all(0 <= x < len(strands) for x in p[:2]) and p[0] != p[1]
        and (len(p) == 2 or 0 <= p[2] < 64) for p in over)
    if not ok:
        raise ConfigError("over must list [a, b] (strand a over strand b wherever they cross) or "
                          "[a, b, n] (at their n-th crossing along a)", path=path,
                          element=f"{where}.over", fix="write over = [[1, 0], [0, 2, 1]]")
    model = YarnModel(st.name, bottom, top, strands, [],
                      WALE_FRACTION_NO_BOTTOM if bottom == 0 else WALE_FRACTION, generated=False)
    geo = [sample_polyline(square_to_reference(s.points, bottom, top))[0] for s in strands]
    for a in range(len(strands)):
        for b in range(a + 1, len(strands)):
            hits = sorted(polyline_crossings(geo[a], geo[b]), key=lambda c: c[0])
            for n_hit, (_, _, p) in enumerate(hits):
                rules = [(x, y) for x, y, *k in over if {x, y} == {a, b}
                         and (not k or k[0] == n_hit if x == a else not k or _nth(k[0], n_hit))]
                if len(rules) != 1:
                    raise ConfigError(f"strands {a} and {b} cross at ({p[0]:.2f}, {p[1]:.2f}) (their "
                                      f"crossing {n_hit} along strand {a}) and over gives "
                                      f"{'no' if not rules else 'more than one'} order there",
                                      path=path, element=f"{where}.over",
                                      fix=f"add [{a}, {b}, {n_hit}] or [{b}, {a}, {n_hit}]")
                top_strand, bottom_strand = rules[0]
                model.crossings.append(Crossing(top_strand, bottom_strand, float(p[0]), float(p[1])))
    _check_ports(model, path, where)
    try:
        assign_offsets(model)
    except ValueError as err:
        raise ConfigError(str(err), path=path, element=f"{where}.over",
                          fix="a strand cannot be over and under at one place: check the orders "
                              "of crossings that lie close together") from None
    return model


def _nth(k: int, n_hit: int) -> bool:
    """[b, a, n] counts crossings along strand a of the pair, like [a, b, n]."""
    return k == n_hit


def _check_ports(model: YarnModel, path, where) -> None:
    """A model uses every crossing its face's edges have exactly once."""
    want = {("left",), ("right",)}
    want |= {("bottom", i, c) for i in range(model.bottom) for c in (0, 1)}
    want |= {("top", j, c) for j in range(model.top) for c in (0, 1)}
    used = [p for s in model.strands for p in (s.start, s.end)]
    if sorted(used) != sorted(want):
        missing = sorted(want - set(used))
        raise ConfigError(f"the strands must start or end once at each of the face's "
                          f"{len(want)} crossings; {'missing ' + str(missing) if missing else 'some are used twice'}",
                          path=path, element=where,
                          fix="every wale edge has one crossing, every course edge two")


def model_for(st: StitchType, bottom: int, top: int) -> YarnModel:
    """The hand model of a type's yarn table, else the generated one."""
    if st.yarn:
        return hand_model(st, bottom, top)
    return generated_model(st, bottom, top)
