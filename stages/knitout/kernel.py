"""The knitout kernel: a stitch mesh in, a knitout program and a loop -> needle map out; no
file I/O. L loops (loops.LoopModel order: row by row, left to right)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stitchmesh.formats.mesh import KnitMesh
from stitchmesh.stages.knitout.loops import KnitoutError, LoopModel, loop_model
from stitchmesh.stages.knitout.schedule import Machine, Program, schedule

__all__ = ["KnitoutError", "KnitoutResult", "Machine", "knitout", "machine_from_params"]


@dataclass
class KnitoutResult:
    """model: our knit graph; program: the knitout lines and where each loop is made.
    loop_face (L,) int64, loop_edge (L,) int64 course edge, loop_row (L,) int32, loop_bed (L,)
    int8 (0 front, 1 back), loop_needle (L,) int32, loop_pass (L,) int32 carriage pass."""

    model: LoopModel
    program: Program

    @property
    def text(self) -> str:
        return self.program.text

    def figures(self) -> dict:
        """Loops, rows, passes, transfers, racks and the largest rack."""
        p = self.program
        return {"loops": self.model.n_loops, "rows": len(self.model.rows),
                "tube": bool(self.model.row_closed[0]), "passes": p.passes,
                "transfers": p.transfers, "racks": p.racks, "max_rack": p.max_rack,
                "needles": int(np.ptp(p.loop_needle)) + 1 if self.model.n_loops else 0}


def machine_from_params(p) -> Machine:
    """A Machine from the stage's parameters (a mapping with width, gauge, rack_limit,
    carrier, cast_on, bind_off)."""
    return Machine(width=int(p["width"]), gauge=int(p["gauge"]),
                   rack_limit=int(p["rack_limit"]), carrier=int(p["carrier"]),
                   cast_on=str(p["cast_on"]), bind_off=str(p["bind_off"]))


def knitout(mesh: KnitMesh, machine: Machine) -> KnitoutResult:
    """The knitout program of a stitch mesh (a flat piece or a tube) on ``machine``; refuses
    (KnitoutError, naming the face or row) what has no machine plan."""
    if not 1 <= machine.carrier <= machine.carriers:
        raise KnitoutError(f"carrier {machine.carrier} is not one of the machine's "
                           f"1..{machine.carriers}", element="carrier")
    model = loop_model(mesh)
    return KnitoutResult(model, schedule(model, machine))
