"""Shaping rows of a tube (rows that change the loop count): the new ring's needles, and the
loops below shifted there along their own beds at half gauge by the empty needles of the other
parity on the opposite bed (transit needles), at most ``step`` needles a round; a decrease's
loops stacked in the catalog's order (the front loop arrives last: an upper loop that would
come first waits on a transit needle). K new loops, H loops below."""

from __future__ import annotations

from dataclasses import dataclass

from stitchmesh.stages.knitout.loops import KnitoutError

HOME, TRANSIT = 0, 1


def ring_layout(k: int, offset: int) -> list[tuple[int, int]]:
    """(bed, needle) of the K slots of a half-gauge ring, ``offset`` (even) needles to the
    right: the first half (the larger) on the odd back needles leftwards, the rest on the
    even front needles rightwards (bed 0 front, 1 back)."""
    h = k - k // 2
    return [(1, 2 * (h - 1 - i) + 1 + offset) if i < h else (0, 2 * (i - h) + offset)
            for i in range(k)]


def _targets(where: dict, parents: list[list[int]], rotation: int, offset: int):
    """(slot of each new loop, the largest shift in needles), or None where a loop below
    would change bed (half of the ring)."""
    layout = ring_layout(len(parents), offset)
    slots = [layout[(j + rotation) % len(parents)] for j in range(len(parents))]
    worst = 0
    for slot, below in zip(slots, parents):
        for h in below:
            bed, n = where[h]
            if bed != slot[0]:
                return None
            worst = max(worst, abs(slot[1] - n))
    return slots, worst


def plan(where: dict, parents: list[list[int]], width: int, row: int,
         faces: list[int]) -> list[tuple[int, int]]:
    """The slots (bed, needle) of the new ring, in the row's order, that shift the loops below
    least with each on its bed; ``where``: loop below -> (its bed, needle)."""
    needles = [where[h][1] for below in parents for h in below]
    k = len(parents)
    guess = (min(needles) + max(needles)) // 2 - (k - k // 2) + 1
    best = None
    for offset in range(guess - guess % 2 - 4, guess + 6, 2):
        if offset < 0 or 2 * (k - k // 2) + offset > width:
            continue
        for rotation in range(k):
            got = _targets(where, parents, rotation, offset)
            if got is not None and (best is None or got[1] < best[1]):
                best = got
    if best is None:
        raise KnitoutError(f"row {row}: no ring of {k} loops keeps every loop below on its "
                           "bed (shaping that moves loops round the tube's ends is not "
                           "scheduled yet)", element=f"row {row}", faces=faces)
    return best[0]


@dataclass
class Hop:
    """One loop's move in a round: from ``start`` (kind, needle) by way of the transit needle
    ``via`` (None: it goes from where it is straight to ``end``, (kind, needle)); forward: the
    transit needle is the landing one (it leaves at the rack of the move, lands at rack 0),
    else the one opposite its start (it leaves at rack 0)."""

    start: tuple[int, int]
    via: int | None
    end: tuple[int, int]
    forward: bool = False


class Shift:
    """The loops below a shaping row, moved round by round to their targets (needles on their
    home beds); ``bottom``: upper loop of a stack -> the loop it must arrive after."""

    def __init__(self, pos: dict, target: dict, bottom: dict, step: int) -> None:
        self.pos = {h: (HOME, n) for h, n in pos.items()}
        self.target, self.bottom, self.step = target, bottom, step

    def arrived(self, h: int) -> bool:
        return self.pos[h] == (HOME, self.target[h])

    def _toward(self, n: int, h: int) -> int:
        d = self.target[h] - n
        return n + max(-self.step, min(self.step, d))

    def _wish(self, h: int) -> Hop | None:
        """What loop ``h`` would do this round, alone."""
        kind, n = self.pos[h]
        b = self.bottom.get(h)
        early = b is not None and not self.arrived(b)
        if kind == TRANSIT:
            return None if early else Hop((kind, n), None, (HOME, self._toward(n, h)))
        if self.arrived(h) and not early:
            return None
        land = self._toward(n, h)
        if early and (land == self.target[h] or n == self.target[h]):
            return Hop((kind, n), None, (TRANSIT, n))          # wait off the bed
        return Hop((kind, n), n, (HOME, land))

    def _conflicts(self, hops: dict) -> list[int]:
        """Loops whose hop cannot go with the others this round."""
        bad = []
        stay_home = {self.pos[h][1]: h for h in self.pos if h not in hops
                     and self.pos[h][0] == HOME}
        # a loop leaving a transit needle lands after every loop leaving its home needle
        # (schedule._hop_round), so a transit needle taken at the round's start is not free
        taken_transit = {self.pos[h][1] for h in self.pos if self.pos[h][0] == TRANSIT}
        vias, lands = {}, {}
        for h, hop in hops.items():
            if hop.via is not None:
                vias.setdefault(hop.via, []).append(h)
            if hop.end[0] == TRANSIT:
                vias.setdefault(hop.end[1], []).append(h)
            else:
                lands.setdefault(hop.end[1], []).append(h)
        for h, hop in hops.items():
            if hop.via is not None and (hop.via in taken_transit or len(vias[hop.via]) > 1):
                if not hop.forward and self._forward(h, hop, taken_transit, vias):
                    continue
                bad.append(h)
            elif hop.end[0] == TRANSIT:
                if hop.end[1] in taken_transit or len(vias[hop.end[1]]) > 1:
                    bad.append(h)
            else:
                q = stay_home.get(hop.end[1])
                if q is not None and not (self.bottom.get(h) == q and self.arrived(q)):
                    bad.append(h)
                elif len(lands[hop.end[1]]) > 1 and (h in self.bottom or
                                                     self._another_bottom(h, lands[hop.end[1]])):
                    bad.append(h)
        return bad

    def _another_bottom(self, h: int, landing: list[int]) -> bool:
        """Whether a bottom loop (of another stack) before ``h`` in ``landing`` (the loops
        landing on one needle this round) lands there too: stacks do not merge."""
        bottoms = [q for q in landing if q not in self.bottom]
        return bool(bottoms) and bottoms[0] != h

    def _forward(self, h: int, hop: Hop, taken_transit: set, vias: dict) -> bool:
        """Use the transit needle at the landing needle instead (leaving at the rack of the
        move, landing at rack 0) where it is free."""
        n = hop.end[1]
        if n in taken_transit or vias.get(n):
            return False
        vias[hop.via].remove(h)
        vias.setdefault(n, []).append(h)
        hop.via, hop.forward = n, True
        return True

    def round(self) -> dict[int, Hop]:
        hops = {h: hop for h in self.pos if (hop := self._wish(h)) is not None}
        while True:
            bad = self._conflicts(hops)
            if not bad:
                break
            for h in bad:
                del hops[h]
        for h, hop in hops.items():
            self.pos[h] = hop.end
        return hops


def shift_rounds(pos: dict, target: dict, bottom: dict, step: int, row: int,
                 faces: list[int]) -> list[dict]:
    """The rounds of hops (loop -> Hop) that take every loop below to its target."""
    s, rounds = Shift(pos, target, bottom, step), []
    while not all(s.arrived(h) for h in s.pos):
        go = s.round()
        if not go or len(rounds) > 4 * len(pos) + 8:
            raise KnitoutError(f"row {row}: the loops below cannot be shifted to the new "
                               "ring", element=f"row {row}", faces=faces)
        rounds.append(go)
    return rounds


def stack_bottoms(parents: list[list[int]]) -> dict[int, int]:
    """Upper loop of each decrease's stack -> the loop just below it (arriving before)."""
    out = {}
    for stack in parents:                     # front first: the front arrives last
        for upper, lower in zip(stack, stack[1:]):
            out[upper] = lower
    return out
