"""Our patterns written as KnitSpeak (patterns/README.md, "KnitSpeak"): each face named by
the KnitSpeak stitches that make it (found by running the meanings of knitspeak_faces
forward), one ``*...; rep from *`` statement per row, as rounds or as flat rows whose even
ones are worked from the wrong side."""

from __future__ import annotations

import re
from dataclasses import replace

from stitchmesh import interrupt
from stitchmesh.catalog import Catalog
from stitchmesh.stages.pattern.knitspeak import KnitSpeakError
from stitchmesh.stages.pattern.knitspeak_faces import (FACES, MADE, CABLE_KINDS, Face,
                                                       cable_faces, stitch_meaning)
from stitchmesh.stages.pattern.textformat import Pattern
from stitchmesh.stages.pattern.textformat import Stitch as PatternStitch


def _inverse() -> dict[tuple, list[str]]:
    """(face as seen from the side worked, without marks) -> the KnitSpeak stitches that make
    it, in working order; built by running the meanings forward, the first one found kept."""
    out: dict[tuple, list[str]] = {}
    made = ["yo", "m1l", "m1r", "m1lp", "m1rp"]
    singles = [n for n in FACES if n not in ("k tbl", "p tbl", "sl1-k2tog-psso", "s2kp",
                                              "sl2-k1-p2sso")] + ["sl1"]
    for main in singles:
        (face,) = stitch_meaning(main, "RS", 0)
        out.setdefault(_plain(face), [main])
        if not face.takes_loop():
            continue
        for before in [[], *[[m] for m in made], *[[m, n] for m in made for n in made]]:
            for after in [[], *[[m] for m in made], *[[m, n] for m in made for n in made]]:
                if len(face.actions) + len(before) + len(after) > 3 or not (before or after):
                    continue
                actions = (*[MADE[m] for m in reversed(after)], *face.actions,
                           *[MADE[m] for m in reversed(before)])
                out.setdefault(_plain(replace(face, actions=actions)), [*before, main, *after])
    return out


def _plain(face: Face) -> tuple:
    return (face.bottom, face.actions, face.stack, face.special)


_INVERSE: dict[tuple, list[str]] | None = None


def _face_of(st: PatternStitch, catalog: Catalog) -> Face:
    t = catalog.find(st.name)
    if t is None:
        raise KnitSpeakError(f"unknown stitch type {st.name!r}", fix="check the pattern")
    special = st.name if st.name == "s" else ""
    actions = tuple(a + (f"_{w}" if w else "") for a, w in
                    zip(t.actions, t.twists or (0,) * len(t.actions))) if not special else ()
    stack = tuple(t.stack) if st.bottom > 1 else ()
    return Face(st.bottom, actions, stack, st.cable_shift, st.cable_order, special)


def _row_tokens(faces: list[Face], number: int, path: str) -> list[str]:
    """KnitSpeak stitches of one row (faces seen from the side worked) in working order."""
    global _INVERSE
    if _INVERSE is None:
        _INVERSE = _inverse()
    out: list[str] = []
    i = len(faces) - 1                   # working order: right to left seen from that side
    while i >= 0:
        interrupt.check()
        f = faces[i]
        if f.shift:
            name = next((c for n in range(2, min(i + 1, 64) + 1)
                         if (c := _cable_name(faces[i - n + 1:i + 1]))), None)
            if not name:
                raise KnitSpeakError(f"the cable mark on stitch {i + 1} (from the left) of row "
                                     f"{number} has no KnitSpeak name: it is part of no A/B "
                                     "RC, LC, RPC, LPC, RSC or LSC", path=path,
                                     fix="export patterns whose cables KnitSpeak names")
            out.append(name)
            i -= int(name.split()[0].split("/")[0]) + int(name.split()[0].split("/")[1])
            continue
        tokens = _INVERSE.get(_plain(f))
        if tokens is None:
            raise KnitSpeakError(f"stitch type {Face.type_name(f)!r} (row {number}, stitch "
                                 f"{i + 1} from the left) has no KnitSpeak name", path=path,
                                 fix="export patterns made of the stitches patterns/README.md "
                                     "maps")
        out.extend(tokens)
        i -= 1
    return out


def _cable_name(run: list[Face]) -> str | None:
    n = len(run)
    for kind in CABLE_KINDS:
        for a in range(1, n):
            if [g.key() for g in cable_faces(a, n - a, kind)] == [g.key() for g in run]:
                return f"{a}/{n - a} {kind}"
    return None


def _compress(tokens: list[str]) -> str:
    out, i = [], 0
    while i < len(tokens):
        j = i
        while j < len(tokens) and tokens[j] == tokens[i]:
            j += 1
        tok, n = tokens[i], j - i
        if re.fullmatch(r"[kp]", tok):
            out.append(f"{tok}{n}")
        else:
            out.extend([tok] * n)
        i = j
    return ", ".join(out)


def format_knitspeak(p: Pattern, catalog: Catalog, flat: bool = False, path: str = "") -> str:
    """KnitSpeak for a pattern: one ``*...; rep from *`` statement per row, as rounds, or as
    flat rows whose even ones are worked from the wrong side (``flat``). Raises KnitSpeakError
    for a stitch type that has no KnitSpeak name."""
    lines = [f"({p.name or 'pattern'}: a multiple of {p.width} stitches)"]
    for number, row in enumerate(p.rows, start=1):
        faces = [_face_of(st, catalog) for st in row]
        side = "WS" if flat and number % 2 == 0 else "RS"
        if side == "WS":
            faces = [f.mirrored() for f in reversed(faces)]
        body = _compress(_row_tokens(faces, number, path or p.path))
        head = f"Row {number} ({side})" if flat else f"Round {number}"
        lines.append(f"{head}: *{body}; rep from *.")
    return "\n".join(lines) + "\n"
