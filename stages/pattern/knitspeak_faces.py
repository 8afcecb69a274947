"""The faces of KnitSpeak stitches (patterns/README.md, "KnitSpeak"): each stitch's face as
seen from the side it is worked on (``Face``), mirrored for a wrong-side row; and where the
loops made from nothing (yo, m1l) join their neighbours.

A stitch that makes a loop from nothing has no loop below, so it has no face of its own in a
stitch mesh: it joins the stitch worked just before it or just after it (``k1, yo`` is one
face, one loop below and two above: ``yk`` seen from the front), chosen over the whole row by
``join_made_loops``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace

from stitchmesh import interrupt
from stitchmesh.catalog import Catalog
from stitchmesh.stages.pattern.knitspeak import fail_at


@dataclass(frozen=True)
class Face:
    """One face as seen from the side it is worked on, left to right.

    bottom: loops taken from below; actions: one per loop made ("k", "p", "y", "k_1" for a
    twisted knit); stack: a decrease's stacking order of its loops below; shift, order: the
    cable mark on the course edge below (the loop moves shift stitches, in front if order is
    +1); special: a catalog name used as it is ("s"); group: the cable it belongs to (never cut
    by a repeat); line, column, source: where the KnitSpeak stitch was written, and its name."""

    bottom: int
    actions: tuple[str, ...] = ()
    stack: tuple[int, ...] = ()
    shift: int = 0
    order: int = 0
    special: str = ""
    group: int = 0
    line: int = 0
    column: int = 0
    source: str = ""

    @property
    def top(self) -> int:
        return 1 if self.special else len(self.actions)   # (the specials are 1-1)

    def type_name(self) -> str:
        """The catalog name of the face's stitch type."""
        if self.special:
            return self.special
        if self.stack:
            return "d" + "".join(map(str, self.stack)) + "".join(self.actions)
        return "".join(self.actions)

    def key(self) -> tuple:
        """What makes two faces the same stitch (where they were written aside)."""
        return (self.type_name(), self.bottom, self.shift, self.order)

    def takes_loop(self) -> bool:
        """Whether a made loop (yo, m1) can join this face: a stitch on one loop making at most
        two, or a decrease making one (k2tog, yo is one face, 2-2)."""
        if self.special or self.shift:
            return False
        return len(self.actions) < (2 if self.stack else 3) and (self.bottom == 1 or
                                                                  bool(self.stack))

    def mirrored(self) -> "Face":
        """The same face seen from the other side (a wrong-side row seen from the front)."""
        return replace(self, actions=tuple(_other_side(a) for a in reversed(self.actions)),
                       stack=tuple(self.bottom + 1 - i for i in self.stack),
                       shift=-self.shift, order=-self.order)


def _other_side(action: str) -> str:
    """k <-> p. A twist keeps its sign: legs crossed left over right seen from the front are
    crossed left over right seen from the back too (the front leg moves right and behind)."""
    letter, _, twist = action.partition("_")
    letter = {"k": "p", "p": "k"}.get(letter, letter)
    return f"{letter}_{twist}" if twist else letter


# --- the meaning of each stitch ------------------------------------------------------------
# one-face stitches as seen from the side worked: bottom, actions (left to right), stack
FACES: dict[str, tuple[int, tuple[str, ...], tuple[int, ...]]] = {
    "k": (1, ("k",), ()), "p": (1, ("p",), ()),
    "k1 tbl": (1, ("k_1",), ()), "k tbl": (1, ("k_1",), ()),
    "p1 tbl": (1, ("p_1",), ()), "p tbl": (1, ("p_1",), ()),
    "kfb": (1, ("p", "k"), ()),                 # the bar (purl-like) left of the knit
    "pfb": (1, ("k", "p"), ()),                 # our reading: the bar (knit-like) left of it
    "ctr dbl inc": (1, ("k", "k", "k"), ()),    # three knits from one stitch
    "1-to-3 inc": (1, ("k", "y", "k"), ()),     # (k1, yo, k1) in one stitch
    "k2tog": (2, ("k",), (1, 2)), "ssk": (2, ("k",), (2, 1)),
    "k3tog": (3, ("k",), (1, 2, 3)), "sssk": (3, ("k",), (3, 2, 1)),
    "sk2p": (3, ("k",), (3, 1, 2)), "sl1-k2tog-psso": (3, ("k",), (3, 1, 2)),
    "cdd": (3, ("k",), (2, 1, 3)), "s2kp": (3, ("k",), (2, 1, 3)),
    "sl2-k1-p2sso": (3, ("k",), (2, 1, 3)),
    "p2tog": (2, ("p",), (2, 1)), "ssp": (2, ("p",), (1, 2)),
    "p3tog": (3, ("p",), (3, 2, 1)), "sssp": (3, ("p",), (1, 2, 3)),
    "cddp": (3, ("p",), (2, 3, 1)),
}
# loops made from nothing, joined to a neighbouring face
MADE = {"yo": "y", "m1l": "k_-1", "m1": "k_-1", "m1r": "k_1", "m1lp": "p_-1", "m1rp": "p_1",
         "incl": "k", "incr": "k", "inclp": "p", "incrp": "p"}
# slipped stitches: the catalog's s has the yarn behind it seen from the front, so it is a slip
# with the yarn at the back on a RS row and with the yarn in front on a WS row
SLIPS = {"sl1": None, "sl 1": None, "sl1 wyib": "RS", "sl 1 wyib": "RS", "sl1 wyif": "WS",
          "sl 1 wyif": "WS"}
_CABLE = re.compile(r"(\d)/(\d) (RC|LC|RPC|LPC|RSC|LSC|RT|LT|RPT|LPT)")
CABLE_KINDS = ("RC", "LC", "RPC", "LPC", "RSC", "LSC")


def cable_faces(a: int, b: int, kind: str, group: int = 0) -> list[Face]:
    """The faces of an A/B cable, left to right seen from the side worked: the A stitches
    cross in front of the B (knotty-stitch.xml's hand instructions: ``rc-1/2`` slips 2 to the
    cable needle behind, knits 1, then the 2; ``lc-2/1`` slips 2 in front, knits 1, then the
    2). A right cross carries the A loops (on the left) B stitches right in front and the B
    loops A stitches left behind; a left cross carries the A loops (on the right) B stitches
    left in front and the B loops A stitches right behind. A face's shift and order are those
    of the loop that leaves from under it; its action is that of the stitch made on the loop
    that lands on it. A purl cross purls the stitches that land behind; a slipped cross (RSC,
    LSC, our reading of stitch-maps' slip cross) slips those that land in front (the catalog's
    ``s``, the yarn behind them) and knits those behind. Twists (RT, LT) are 1/1-style crosses
    and are modelled as the cables."""
    kind = {"RT": "RC", "LT": "LC", "RPT": "RPC", "LPT": "LPC"}.get(kind, kind)
    n, right = a + b, kind in ("RC", "RPC", "RSC")
    out = []
    for x in range(n):
        if right:      # leaving: A (x < a) right by B, in front; lands: B on x < b, behind
            shift, order, lands_in_front = (b, 1, x >= b) if x < a else (-a, -1, x >= b)
        else:          # leaving: B (x < b) right by A, behind; lands: A on x < a, in front
            shift, order, lands_in_front = (a, -1, x < a) if x < b else (-b, 1, x < a)
        if kind in ("RSC", "LSC") and lands_in_front:
            out.append(Face(1, special="s", shift=shift, order=order, group=group))
            continue
        action = "p" if kind in ("RPC", "LPC") and not lands_in_front else "k"
        out.append(Face(1, (action,), shift=shift, order=order, group=group))
    return out


def stitch_meaning(name: str, side: str, group: int) -> list[Face] | str | None:
    """A stitch's faces seen from the side it is worked on (left to right), or the action of a
    loop it makes from nothing (yo: "y"), or None where our catalog has no face for it."""
    if name in FACES:
        bottom, actions, stack = FACES[name]
        return [Face(bottom, actions, stack)]
    if name in MADE:
        return MADE[name]
    if name in SLIPS:
        wanted = SLIPS[name]
        return [Face(1, special="s")] if wanted in (None, side) else None
    m = _CABLE.fullmatch(name.upper())
    if m:
        return cable_faces(int(m.group(1)), int(m.group(2)), m.group(3), group)
    return None


def _room(face: Face) -> int:
    """How many made loops a face can still take: three loops above at most, two for a
    decrease."""
    return (2 if face.stack else 3) - len(face.actions) if face.takes_loop() else 0


def _cost(face: Face, loops: int) -> int:
    """How much a face making ``loops`` loops is avoided: one loop 0, two 2, three 8, and a
    decrease that takes a yarn-over 1 more (it does so only where no plain stitch can)."""
    return 2 * (loops - 1) ** 2 + (1 if face.stack and loops > 1 else 0)


def join_made_loops(working: list[Face], runs: list[list], path: str, side: str = "RS",
                     catalog: Catalog | None = None,
                     copies: list[int] | None = None) -> list[Face]:
    """Each loop made from nothing (yo, m1l) joins one of the two faces worked beside it.

    working: faces in working order; runs[i]: the made loops between face i - 1 and face i
    (runs[0] before the first, runs[-1] after the last), each (action, name, line, column,
    copy); copies[i]: the copy of the row's ``*...*`` face i belongs to (0 outside it; None:
    all 0). The loops of a run go, in order, the first ones to the face before and the rest
    to the face after; over the row the split first makes as few loops as it can join a face
    of another copy of the repeat (or an edge stitch: ``k1, *yo, ssk, ...`` joins each yo to
    its ssk, not to the stitch before, so that every copy of the repeat has the same faces and
    the repeat can be cut out where it is written), then as few faces with three loops (then
    two), and on a tie more loops join the stitch worked before them. Dynamic programming
    along the row, exact; a run no split can place is refused with its first loop's line and
    column. Linear in the row: at most four states a face (the loops a face can still take),
    each trying the loops of one run."""
    n = len(working)
    if not any(runs):
        return working
    copies = [0] * n if copies is None else copies
    if n == 0:
        _, name, line, column, _ = runs[0][0]
        fail_at(f"'{name}' has no stitch beside it to join", path, line, column,
              "put a k or p beside it")
    rooms = [_room(f) for f in working]
    base = [len(f.actions) for f in working]
    m = [len(r) for r in runs]
    known: dict[tuple, bool] = {}

    def joined(i: int, s_in: int, x: int) -> Face:
        """Face i with the last s_in loops of the run before it and the first x after it."""
        f = working[i]
        after, before = runs[i + 1][:x], runs[i][len(runs[i]) - s_in:]
        return replace(f, actions=(*(a[0] for a in reversed(after)), *f.actions,
                                   *(b[0] for b in reversed(before))))

    def allowed(i: int, s_in: int, x: int) -> bool:
        if catalog is None or not (s_in or x):
            return True
        f = working[i]        # the answer depends on the face's shape and the loops joined
        key = (f.bottom, f.actions, f.stack, f.special, f.shift, f.order,
               tuple(a[0] for a in runs[i + 1][:x]), tuple(b[0] for b in runs[i][m[i] - s_in:]))
        if key not in known:
            face = joined(i, s_in, x)
            name = (face.mirrored() if side == "WS" else face).type_name()
            known[key] = catalog.find(name) is not None
        return known[key]
    def strangers(i: int, s_in: int, x: int) -> int:
        """How many of the loops given to face i belong to another copy of the repeat."""
        given = (*runs[i + 1][:x], *runs[i][m[i] - s_in:])
        return sum(loop[4] != copies[i] for loop in given)
    inf = (1 << 60, 0, 0)
    # best[i][s]: (loops joined to another copy, cost, loops joined forward) of faces before
    # i, with s loops of run i given to face i; choice[i][s]: the x (loops of run i given to
    # face i - 1) that reached it
    best: list[dict[int, tuple[int, int, int]]] = ([{m[0]: (0, 0, m[0])}] if m[0] <= rooms[0]
                                                   else [{}])
    choice: list[dict[int, int]] = [{}]
    for i in range(n):
        interrupt.check()
        nxt: dict[int, tuple[int, int, int]] = {}
        how: dict[int, int] = {}
        last = i == n - 1
        for s_in, (crossed, cost, forward) in best[i].items():
            for x in ([m[i + 1]] if last else range(m[i + 1], -1, -1)):
                if s_in + x > rooms[i] or not allowed(i, s_in, x):
                    continue
                given = 0 if last else m[i + 1] - x
                if not last and given > rooms[i + 1]:
                    continue
                c = (crossed + strangers(i, s_in, x),
                     cost + _cost(working[i], base[i] + s_in + x), forward + given)
                if c < nxt.get(given, inf):
                    nxt[given], how[given] = c, (s_in, x)
        best.append(nxt)
        choice.append(how)
        if not nxt:
            run = next((r for r in runs[:i + 2][::-1] if r), runs[i + 1] or runs[i])
            _, name, line, column, _ = run[0]
            fail_at(f"'{name}' cannot join a stitch beside it (a face needs a loop below): its "
                  "neighbours are decreases or cables, already make three loops, or would make "
                  "a face our catalog has no stitch type for", path, line, column,
                  "put a k or p beside it")
    # walk back: face i gets s_i loops before it and x_{i+1} after it
    given = min(best[n], key=best[n].get)
    out = list(working)
    for i in range(n - 1, -1, -1):
        s_in, x = choice[i + 1][given]
        # made after face i in working order: on its left (the last made leftmost); made
        # before it: on its right
        if s_in or x:
            out[i] = joined(i, s_in, x)
        given = s_in
    return out
