"""Edge labels given in a text file, one edge a line: ``v0 v1 label`` (commas or spaces;
label ``wale``/``w`` or ``course``/``c``; 0-based vertex ids of the input mesh; ``#`` comments).
Every edge of the mesh must be listed exactly once."""

from __future__ import annotations

import re

import numpy as np

from stitchmesh.errors import LabelError
from stitchmesh.formats.schema import EDGE_COURSE, EDGE_WALE
from stitchmesh.numerics.topology import EdgeTopology

WORDS = {"wale": EDGE_WALE, "w": EDGE_WALE, "course": EDGE_COURSE, "c": EDGE_COURSE}
FIX = "write one line per edge: 'v0 v1 wale' or 'v0 v1 course' (0-based vertex ids)"


def read_labels_file(path: str, topo: EdgeTopology, n_vertices: int) -> np.ndarray:
    """(E,) int8 labels for the edges of ``topo`` read from ``path``."""
    try:
        text = open(path, encoding="utf-8").read()
    except OSError as exc:
        raise LabelError(f"cannot read the labels file ({exc.strerror})", path=path,
                         fix="check labels_file in pipeline.toml (relative to that file)") from None
    index = {(int(a), int(b)): e for e, (a, b) in enumerate(topo.edges.tolist())}
    labels = np.zeros(len(topo.edges), dtype=np.int8)
    first_line = np.zeros(len(topo.edges), dtype=np.int64)
    for line_no, line in enumerate(text.splitlines(), 1):
        body = line.split("#", 1)[0]
        tokens = [(m.group(), m.start() + 1) for m in re.finditer(r"[^\s,]+", body)]
        if not tokens:
            continue
        if len(tokens) != 3:
            raise LabelError(f"expected 3 fields, found {len(tokens)}", path=path,
                             element=f"line {line_no}, column {tokens[0][1]}", fix=FIX)
        ids = []
        for tok, col in tokens[:2]:
            if not tok.isdigit() or int(tok) >= n_vertices:
                raise LabelError(f"{tok!r} is not a vertex id of the mesh (0..{n_vertices - 1})",
                                 path=path, element=f"line {line_no}, column {col}", fix=FIX)
            ids.append(int(tok))
        word, col = tokens[2]
        if word.lower() not in WORDS:
            raise LabelError(f"unknown label {word!r}", path=path,
                             element=f"line {line_no}, column {col}", fix=FIX)
        a, b = min(ids), max(ids)
        e = index.get((a, b))
        if e is None:
            raise LabelError(f"vertices {ids[0]} and {ids[1]} are not joined by an edge",
                             path=path, element=f"line {line_no}, column {tokens[0][1]}",
                             fix="list only edges of the input mesh")
        if labels[e]:
            raise LabelError(f"edge {ids[0]}-{ids[1]} is listed twice (first on line "
                             f"{first_line[e]})", path=path,
                             element=f"line {line_no}, column {tokens[0][1]}",
                             fix="keep one line per edge")
        labels[e] = WORDS[word.lower()]
        first_line[e] = line_no
    missing = np.flatnonzero(labels == 0)
    if missing.size:
        shown = ", ".join(f"{topo.edges[e, 0]}-{topo.edges[e, 1]}" for e in missing[:10])
        raise LabelError(f"{missing.size} edge(s) have no label: {shown}", path=path,
                         element=f"edge {topo.edges[missing[0], 0]}-{topo.edges[missing[0], 1]}",
                         fix="add a line for every edge of the mesh")
    return labels


def write_labels_file(path: str, edges: np.ndarray, labels: np.ndarray) -> None:
    """Write labels in the format read_labels_file reads."""
    names = {EDGE_WALE: "wale", EDGE_COURSE: "course"}
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("# v0 v1 label\n")
        for (a, b), lab in zip(edges.tolist(), labels.tolist()):
            fh.write(f"{a} {b} {names[lab]}\n")
