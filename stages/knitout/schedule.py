"""Carriage passes for a loop model (loops.LoopModel): where each loop sits (bed, needle), the
transfers that bring it to the bed its stitch needs, and the knitout lines of every pass.

A flat piece is knitted at full gauge on the front bed, rows back and forth (row 0 ends at the
right, odd rows go leftwards); a purl is a knit on the back bed, its loop moved there by a
transfer at rack 0 before the pass. A tube is knitted at half gauge: the first half of each
ring (in the ring's left-to-right order, the larger half for an odd count) on the odd back
needles, leftwards, the second half on the even front needles, rightwards, so every needle has an empty one opposite it for the
transfers of purls. In a row that keeps the loop count each new loop takes the needle of the
loop below at its place in the row: the loops a decrease works are moved there and stacked
(by the empty needle opposite, then across at the rack of the move) and a yarn-over is a tuck
on the needle left empty; a tube's row of another loop count shifts the loops below onto a new
ring (shaping.py). Cast-on: alternating tucks (two passes of tucks on every other loop,
twice for a tube); bind-off: a chain, each loop knitted through its head and the bind-off
loop before it, moved onto the head's needle by transfers (rack within the limit). The
carrier comes in with the yarn-inserting hook (inhook, released after the cast-on) and goes
out with outhook; the last loop is dropped."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from stitchmesh.stages.knitout.loops import KNIT, KnitoutError, LoopModel, PURL

FRONT, BACK = 0, 1
BED_NAMES = ("f", "b")


@dataclass(frozen=True)
class Machine:
    """The machine and the choices of the program: width (needles per bed), gauge (needles
    per inch), rack_limit (largest |rack|, needles), carrier (1..carriers), carriers (count),
    cast_on and bind_off (method names)."""

    width: int = 540
    gauge: int = 15
    rack_limit: int = 2
    carrier: int = 3
    carriers: int = 10
    cast_on: str = "alternating-tucks"
    bind_off: str = "chain"


@dataclass
class Program:
    """A knitout program and where its loops are. L loops (LoopModel order).

    lines: knitout lines (no newlines); loop_bed: (L,) int8 FRONT/BACK of the needle the loop
    is made on; loop_needle: (L,) int32 its needle; loop_pass: (L,) int32 the carriage pass
    (0-based, counting knit, tuck and transfer passes) that makes it; loop_line: (L,) int64 the
    1-based line of the instruction that makes it; loop_side: (L,) int8 +1 where the fabric's
    front faces the machine's front bed (flat pieces, a tube's front half), -1 on a tube's back
    half; chain_parents: extra parents of the bind-off loops (loop -> the bind-off loop pulled
    through with its head); passes, transfers, racks (rack instructions), max_rack figures.
    """

    lines: list[str]
    loop_bed: np.ndarray
    loop_needle: np.ndarray
    loop_pass: np.ndarray
    loop_line: np.ndarray
    loop_side: np.ndarray
    chain_parents: dict[int, int] = field(default_factory=dict)
    passes: int = 0
    transfers: int = 0
    racks: int = 0
    max_rack: int = 0

    @property
    def text(self) -> str:
        return "\n".join(self.lines) + "\n"


class _Writer:
    """Knitout lines, the rack, and the carriage passes counted as they are written."""

    def __init__(self, machine: Machine, n_loops: int) -> None:
        self.m = machine
        self.lines = [";!knitout-2", ";;Machine: SWG091N2", f";;Gauge: {machine.gauge}",
                      ";;Carriers: " + " ".join(str(c) for c in range(1, machine.carriers + 1)),
                      ";;Position: Keep", f"; stitchmesh knitout: {machine.width} needles a bed, "
                      f"rack limit {machine.rack_limit}"]
        self.rack_now = 0
        self.p = Program(self.lines, np.zeros(n_loops, np.int8), np.zeros(n_loops, np.int32),
                         np.full(n_loops, -1, np.int32), np.zeros(n_loops, np.int64),
                         np.ones(n_loops, np.int8))
        self.where: dict[int, tuple[int, int]] = {}     # live loop -> (bed, needle)
        self.open_xfers: set[tuple[int, int]] | None = None   # sources of the last xfer pass
        self.row, self.row_faces = 0, []                      # the row being scheduled

    def line(self, text: str) -> None:
        self.lines.append(text)
        self.open_xfers = None

    def rack(self, r: int) -> None:
        if r == self.rack_now:
            return
        if abs(r) > self.m.rack_limit:
            raise KnitoutError(f"row {self.row} needs a transfer at rack {r}, beyond the rack "
                               f"limit {self.m.rack_limit}", element=f"row {self.row}",
                               faces=self.row_faces,
                               fix="raise rack_limit if the machine allows it")
        self.line(f"rack {r}")
        self.rack_now = r
        self.p.racks += 1
        self.p.max_rack = max(self.p.max_rack, abs(r))

    def stitches(self, op: str, direction: str, made: list[tuple[int, int, int]]) -> None:
        """One pass of ``op`` (knit or tuck) in ``direction`` ('+' or '-'): ``made`` lists
        (loop, bed, needle) in pass order; the loops are recorded as made there."""
        if not made:
            return
        self.rack(0)
        for loop, bed, n in made:
            self.make(op, direction, loop, bed, n)
        self.p.passes += 1

    def make(self, op: str, direction: str, loop: int, bed: int, n: int) -> None:
        """Writes one ``op`` (knit or tuck) of ``loop`` on needle n of ``bed`` in this pass
        and records where and when it was made."""
        self.line(f"{op} {direction} {BED_NAMES[bed]}{n} {self.m.carrier}")
        p = self.p
        p.loop_bed[loop], p.loop_needle[loop], p.loop_pass[loop] = bed, n, p.passes
        p.loop_line[loop] = len(self.lines)
        self.where[loop] = (bed, n)

    def xfers(self, rack: int, moves: list[tuple[int, int, int]]) -> None:
        """A transfer pass at ``rack`` (counted with the one before when the machine runs them
        as one: same rack, no source needle used twice): ``moves`` lists (loop, to bed, to
        needle); every loop's source is where it is now, on the other bed."""
        if not moves:
            return
        self.rack(rack)
        to_of = {}
        for loop, bed, n in moves:            # a transfer takes every loop on its needle
            to_of.setdefault(self.where[loop], (bed, n))
        sources = set(to_of)
        merged = self.open_xfers is not None and not (sources & self.open_xfers)
        used = (self.open_xfers or set()) | sources if merged else sources
        riders = [(lp, at) for lp, at in self.where.items() if at in sources]
        for (fb, fn), (bed, n) in sorted(to_of.items(), key=lambda kv: kv[0][1]):
            self.line(f"xfer {BED_NAMES[fb]}{fn} {BED_NAMES[bed]}{n}")
            self.p.transfers += 1
        for lp, at in riders:
            self.where[lp] = to_of[at]
        # the machine runs transfers at one rack from needles not yet used as one pass
        self.p.passes += 0 if merged else 1
        self.open_xfers = used


def _rack_between(a: tuple[int, int], b: tuple[int, int]) -> int:
    """The rack that aligns needle ``a`` with needle ``b`` on the other bed (R = F - B)."""
    front, back = (a, b) if a[0] == FRONT else (b, a)
    return front[1] - back[1]


def _home(tube: bool, n: int) -> int:
    """The bed a loop on needle ``n`` is knitted on as a knit: the front bed for a flat piece,
    at half gauge the front for even needles and the back for odd ones."""
    return BACK if tube and n % 2 else FRONT


def _cast_on(w: _Writer, model: LoopModel, tube: bool) -> None:
    """Needles for the cast-on loops and their alternating tucks."""
    loops = [int(x) for x in model.row_loops[0]]
    n = len(loops)
    if tube:
        h = n - n // 2              # the larger half behind: the hook is right of its first tuck
        place = [(BACK, 2 * (h - 1 - i) + 1) if i < h else (FRONT, 2 * (i - h))
                 for i in range(n)]
        halves = [[i for i in range(h)], [i for i in range(h, n)]]
        w.line(f"inhook {w.m.carrier}")
        for parity in (0, 1):
            for half, direction in zip(halves, "-+"):
                w.stitches("tuck", direction, [(loops[i], *place[i]) for i in half
                                               if i % 2 == parity])
    else:
        place = [(FRONT, i) for i in range(n)]
        w.line(f"inhook {w.m.carrier}")
        w.stitches("tuck", "-", [(loops[i], *place[i]) for i in range(n - 1, -1, -1)
                                 if (n - 1 - i) % 2 == 0])
        w.stitches("tuck", "+", [(loops[i], *place[i]) for i in range(n) if (n - 1 - i) % 2])
    w.line(f"releasehook {w.m.carrier}")
    for i, loop in enumerate(loops):
        w.p.loop_side[loop] = -1 if tube and place[i][0] == BACK else 1


def _needed_bed(tube: bool, needle: int, pull: int) -> int:
    """The bed a stitch of ``pull`` (KNIT or PURL, seen from the fabric's front) is made on."""
    home = _home(tube, needle)
    return home if pull != PURL else 1 - home


def _pass_order(w: _Writer, heads: list[int], tube: bool, direction: str):
    """The row's passes: [(direction, heads in pass order)]; a tube's ring is its back half
    leftwards, then its front half rightwards."""
    key = {h: w.where[h][1] for h in heads}
    if not tube:
        return [(direction, sorted(heads, key=key.get, reverse=direction == "-"))]
    back = [h for h in heads if _home(True, key[h]) == BACK]
    front = [h for h in heads if _home(True, key[h]) == FRONT]
    return [("-", sorted(back, key=key.get, reverse=True)), ("+", sorted(front, key=key.get))]


def _slots(w: _Writer, model: LoopModel, r: int, tube: bool) -> list[int]:
    """The needles of row ``r``'s loops, left to right: those of the loops it works, in the
    same order; for a tube's shaping row (another loop count) a new ring the loops below are
    shifted to; a flat piece's shaping row is refused naming the row."""
    heads, made = model.row_heads[r], model.row_loops[r]
    if len(made) == len(heads):
        return [w.where[int(h)][1] for h in heads]
    if not tube:
        raise KnitoutError(f"row {r} makes {len(made)} loops from {len(heads)}: shaping a "
                           "flat piece is not scheduled yet", element=f"row {r}",
                           faces=[int(f) for f in model.rows[r]])
    return _shape_ring(w, model, [int(c) for c in made], r)


def _shape_ring(w: _Writer, model: LoopModel, made: list[int], r: int) -> list[int]:
    """Shift the loops below a tube's shaping row onto its new ring (shaping.py), stacked;
    the ring's needles, in the row's order."""
    from stitchmesh.stages.knitout import shaping

    parents = [model.loop_parents[c] for c in made]
    heads = [h for below in parents for h in below]
    w.xfers(0, [(h, _home(True, w.where[h][1]), w.where[h][1]) for h in heads
                if w.where[h][0] != _home(True, w.where[h][1])])
    slots = shaping.plan({h: w.where[h] for h in heads}, parents, w.m.width, r, w.row_faces)
    step = 2 * (w.m.rack_limit // 2)
    if step == 0:
        raise KnitoutError(f"row {r}: shifting loops along a half-gauge tube needs rack 2, "
                           f"beyond the rack limit {w.m.rack_limit}", element=f"row {r}",
                           faces=w.row_faces)
    target = {h: slot[1] for below, slot in zip(parents, slots) for h in below}
    home = {h: w.where[h][0] for h in heads}
    for go in _shift_plan(w, {h: w.where[h][1] for h in heads}, target,
                          shaping.stack_bottoms(parents), step, r):
        _hop_round(w, go, home)
    return [slot[1] for slot in slots]


def _shift_plan(w: _Writer, pos: dict, target: dict, bottom: dict, step: int,
                r: int) -> list[dict]:
    """The rounds of shaping hops (shaping.shift_rounds) at the longest step (even needles,
    at most ``step``) that gets every loop below to its target: a long step can find its
    landing needles taken by loops that have arrived, where shorter ones get past."""
    from stitchmesh.stages.knitout import shaping

    for s in range(step, 0, -2):
        try:
            return shaping.shift_rounds(pos, target, bottom, s, r, w.row_faces)
        except KnitoutError:
            if s == 2:
                raise
    raise AssertionError("step is even and at least 2")


def _hop_round(w: _Writer, go: dict, home: dict) -> None:
    """The transfers of one round of shaping hops (shaping.Hop): every loop on its home needle
    leaves (for its transit needle, or to wait on the one opposite), then every loop on a
    transit needle lands, so no transfer takes a loop that landed on its source this round."""
    from stitchmesh.stages.knitout.shaping import TRANSIT

    def place(h: int, kind_needle: tuple[int, int]) -> tuple[int, int]:
        kind, n = kind_needle
        return (1 - home[h] if kind == TRANSIT else home[h], n)

    leave: dict[int, list] = {}
    land: dict[int, list] = {}
    for h, hop in go.items():
        if hop.start[0] == TRANSIT:              # lands after the home needles are left
            end = place(h, hop.end)
            land.setdefault(_rack_between(w.where[h], end), []).append((h, *end))
            continue
        first = place(h, (TRANSIT, hop.via)) if hop.via is not None else place(h, hop.end)
        leave.setdefault(_rack_between(w.where[h], first), []).append((h, *first))
        if hop.via is not None:
            land.setdefault(_rack_between(first, place(h, hop.end)), []).append(
                (h, *place(h, hop.end)))
    for rack in sorted(leave, key=abs):
        w.xfers(rack, leave[rack])
    for rack in sorted(land, key=abs):
        w.xfers(rack, land[rack])


def _gather(w: _Writer, model: LoopModel, made: list[int], slot: list[int],
            tube: bool) -> None:
    """Bring every loop a new loop works onto the new loop's needle and bed, stacked so that
    the front of its stack (the first of loop_parents) arrives last: the bottom loop stays
    (changing bed at rack 0 if need be); the others go to the empty needle opposite (rack 0),
    then across, one layer of the stack after the other, at the rack of each move."""
    depart, stay, layers, waiting = [], [], [], set()
    for c, n in zip(made, slot):
        want = (_needed_bed(tube, n, int(model.loop_pull[c])), n)
        below = model.loop_parents[c]
        if below and all(w.where[h] == (w.where[below[0]][0], n) for h in below):
            if w.where[below[0]][0] != want[0]:          # stacked already (shaping)
                stay.append((below[0], *want))
            continue
        for k, h in enumerate(reversed(below)):
            at = w.where[h]
            if k == 0 and at[1] == n:
                if at[0] != want[0]:
                    stay.append((h, *want))
                continue
            if at[0] == want[0]:
                depart.append((h, 1 - at[0], at[1]))
            waiting.add((1 - want[0], at[1]))           # where it waits before it lands
            while len(layers) <= k:
                layers.append({})
            layers[k][h] = want
    if waiting & {to for layer in layers for to in layer.values()}:
        raise KnitoutError(f"row {w.row}: a decrease's loop would land on a needle another "
                           "loop waits on (knit and purl stitches moving past each other): "
                           "not scheduled yet", element=f"row {w.row}", faces=w.row_faces)
    w.xfers(0, depart + stay)
    for layer in layers:
        by_rack: dict[int, list] = {}
        for h, to in layer.items():
            by_rack.setdefault(_rack_between(w.where[h], to), []).append((h, *to))
        for rack in sorted(by_rack, key=abs):
            w.xfers(rack, by_rack[rack])


def _knit_row(w: _Writer, model: LoopModel, r: int, tube: bool) -> None:
    """Transfers to the needles and beds the row's stitches need (decreases stacked, each
    yarn-over's needle emptied), then its knit pass(es), yarn-overs tucked."""
    made = [int(x) for x in model.row_loops[r]]
    slot = _slots(w, model, r, tube)
    _gather(w, model, made, slot, tube)
    direction = "-" if r % 2 else "+"
    at = {c: (_needed_bed(tube, n, int(model.loop_pull[c])), n) for c, n in zip(made, slot)}
    for d, loops in _loop_passes(made, at, tube, direction):
        for c in loops:
            for h in model.loop_parents[c]:
                del w.where[h]
        groups = [(c, *at[c]) for c in loops]
        _stitch_pass(w, model, d, groups)
        for c in loops:
            w.p.loop_side[c] = -1 if tube and _home(True, at[c][1]) == BACK else 1


def _loop_passes(made: list[int], at: dict, tube: bool, direction: str):
    """The row's passes: [(direction, new loops in pass order)]; a tube's ring is its back
    half leftwards, then its front half rightwards."""
    key = {c: at[c][1] for c in made}
    if not tube:
        return [(direction, sorted(made, key=key.get, reverse=direction == "-"))]
    back = [c for c in made if _home(True, key[c]) == BACK]
    front = [c for c in made if _home(True, key[c]) == FRONT]
    return [("-", sorted(back, key=key.get, reverse=True)), ("+", sorted(front, key=key.get))]


def _stitch_pass(w: _Writer, model: LoopModel, d: str, groups: list) -> None:
    """One pass: a knit for a loop pulled through loops, a tuck on the empty needle for a
    yarn-over."""
    if not groups:
        return
    w.rack(0)
    for loop, bed, n in groups:
        w.make("knit" if model.loop_parents[loop] else "tuck", d, loop, bed, n)
    w.p.passes += 1


def _move(w: _Writer, loop: int, to: tuple[int, int]) -> None:
    """Transfer ``loop`` onto needle ``to``: straight across if ``to`` is on the other bed,
    else by way of the empty needle opposite it."""
    at = w.where[loop]
    if at[0] == to[0]:
        w.xfers(0, [(loop, 1 - at[0], at[1])])
        at = w.where[loop]
    w.xfers(_rack_between(at, to), [(loop, *to)])


def _bind_off(w: _Writer, model: LoopModel, r: int, tube: bool) -> None:
    """The chain bind-off: each loop knitted through its head and the one before."""
    made = [int(x) for x in model.row_loops[r]]
    child = {model.loop_parents[c][-1]: c for c in made}
    moves = [(h, _home(tube, w.where[h][1]), w.where[h][1]) for h in child
             if w.where[h][0] != _home(tube, w.where[h][1])]
    w.xfers(0, moves)
    direction = "-" if r % 2 else "+"
    prev = None
    for d, heads in _pass_order(w, list(child), tube, direction):
        for h in heads:
            c, at = child[h], w.where[h]
            if prev is not None:
                _move(w, prev, at)
                w.p.chain_parents[c] = prev
                del w.where[prev]
            w.stitches("knit", d, [(c, *at)])
            w.p.loop_side[c] = w.p.loop_side[h]
            del w.where[h]
            prev = c
    w.rack(0)
    w.line(f"outhook {w.m.carrier}")
    bed, n = w.where[prev]
    w.line(f"drop {BED_NAMES[bed]}{n}")
    w.p.passes += 1


def schedule(model: LoopModel, machine: Machine) -> Program:
    """The knitout program of ``model`` on ``machine`` (rows as in the module docstring)."""
    if machine.cast_on != "alternating-tucks" or machine.bind_off != "chain":
        raise KnitoutError(f"cast-on '{machine.cast_on}' / bind-off '{machine.bind_off}': "
                           "only alternating-tucks and chain are planned",
                           element="cast_on, bind_off")
    tube = bool(model.row_closed[0])
    widest = max(len(x) for x in model.row_loops)
    need = 2 * (widest - widest // 2) if tube else widest
    if need > machine.width:
        raise KnitoutError(f"the piece needs {need} needles a bed ({widest} loops in a row"
                           f"{', at half gauge' if tube else ''}); the machine has "
                           f"{machine.width}", element="width",
                           fix="a wider machine (width) or a smaller piece")
    w = _Writer(machine, model.n_loops)
    _cast_on(w, model, tube)
    for r in range(1, len(model.rows)):
        w.row, w.row_faces = r, [int(f) for f in model.rows[r]]
        if model.row_plan[r] == "bind-off":
            _bind_off(w, model, r, tube)
        else:
            _knit_row(w, model, r, tube)
    return w.p
