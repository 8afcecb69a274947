"""The verification of a knitout program on the virtual machine of knitout-interpreter (full
validation, a machine of the program's width and rack limit), never by reading our own lines
back: the interpreter's knit graph (knit-graphs: loops, the loops each is pulled through, knit
or purl) is compared with our loop model. Loops are matched by the line of the instruction
that made them, the only thing taken from our side."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

from stitchmesh.stages.knitout.loops import KNIT, NO_PULL, LoopModel
from stitchmesh.stages.knitout.schedule import Machine, Program


@dataclass
class Verification:
    """What the virtual machine made of a program.

    violations: the machine-state violations and warnings raised (text; empty when none);
    loops: loops in its knit graph; passes: its carriage passes; course_loops: loops per
    course of knit-graphs' courses (Knit_Graph.get_courses); differences: where its graph
    differs from ours (text; empty when equal).
    """

    violations: list[str] = field(default_factory=list)
    loops: int = 0
    passes: int = 0
    course_loops: list[int] = field(default_factory=list)
    differences: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.violations and not self.differences


def _machine(m: Machine):
    """A virtual machine of ``m``'s width, rack limit, gauge and carriers that raises every
    violation."""
    from knitout_interpreter.knitout_execution_structures.Knitout_Knitting_Machine import (
        Knitout_Knitting_Machine, Knitout_Machine_Specification)
    from virtual_knitting_machine.Knitting_Machine_Specification import Knitting_Position

    spec = Knitout_Machine_Specification(gauge=m.gauge, carrier_count=m.carriers,
                                         needle_count=m.width, maximum_rack=m.rack_limit,
                                         position=Knitting_Position.Keep)
    return Knitout_Knitting_Machine(machine_specification=spec)


def run_program(text: str, machine: Machine):
    """(executer or None, violations): ``text`` run on the virtual machine."""
    from knitout_interpreter.knitout_execution import Knitout_Executer
    from knitout_interpreter.knitout_language.Knitout_Parser import parse_knitout

    violations: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            ex = Knitout_Executer(parse_knitout(text, pattern_is_file=False), _machine(machine))
        except Exception as err:          # a violation stops the run: it is the finding
            violations.append(f"{type(err).__name__}: {err}")
            ex = None
    violations += [f"{w.category.__name__}: {w.message}" for w in caught]
    return ex, violations


def _expected_pull(model: LoopModel, program: Program, loop: int, parent: int) -> int:
    """Our pull of ``loop`` through ``parent`` in the machine's frame (front bed = knit):
    the face's pull, turned over where the fabric's back faces the machine's front."""
    if parent == program.chain_parents.get(loop):
        pull = KNIT
    else:
        pull = int(model.loop_pull[loop])
    return pull * int(program.loop_side[loop])


def compare(model: LoopModel, program: Program, graph) -> list[str]:
    """Differences between the interpreter's knit graph and ours: loops without a match,
    parents, their stacking order (knit-graphs lists a stack bottom first, the loop that
    arrived last on the needle on top; ours front first) and pull directions."""
    from knit_graphs.Pull_Direction import Pull_Direction

    ours = {int(line): loop for loop, line in enumerate(program.loop_line)}
    theirs = {}
    out = []
    for lp in graph.sorted_loops:
        line = lp.source_instruction.original_line_number + 1
        if line not in ours:
            out.append(f"loop {lp.loop_id} (line {line}) is none of ours")
            continue
        theirs[ours[line]] = lp
    out += [f"our loop {x} (line {program.loop_line[x]}) was not made"
            for x in range(model.n_loops) if x not in theirs]
    back = {lp.loop_id: x for x, lp in theirs.items()}
    for x, lp in theirs.items():
        want = set(model.loop_parents[x]) | ({program.chain_parents[x]}
                                              if x in program.chain_parents else set())
        order = [back.get(p, -1) for p in lp.parent_loop_ids]
        got = set(order)
        if got != want:
            out.append(f"loop {x}: pulled through {sorted(got)}, ours {sorted(want)}")
            continue
        if x not in program.chain_parents and order[::-1] != model.loop_parents[x]:
            out.append(f"loop {x}: stacked {order[::-1]} front first, ours "
                       f"{model.loop_parents[x]}")
        for parent in want:
            d = graph.get_pull_direction(theirs[parent], lp)
            got_pull = KNIT if d is Pull_Direction.BtF else -KNIT
            if _expected_pull(model, program, x, parent) not in (got_pull, NO_PULL):
                out.append(f"loop {x} through {parent}: {d.name}, ours the other way")
    return out


def our_courses(model: LoopModel, program: Program) -> list[int]:
    """Loops per course of our graph, courses cut as knit-graphs cuts them (get_courses):
    in the order the loops are made, a course ends before a loop pulled through one of it.
    That is our rows, except that a chain bind-off is a course per loop and a yarn-over
    that starts a row's knitting joins the course before."""
    out, course = [], set()
    for x in sorted(range(model.n_loops), key=lambda i: program.loop_line[i]):
        parents = set(model.loop_parents[x]) | ({program.chain_parents[x]}
                                                 if x in program.chain_parents else set())
        if parents & course:
            out.append(len(course))
            course = set()
        course.add(x)
    return out + [len(course)] if course else out


def verify(model: LoopModel, program: Program, machine: Machine) -> Verification:
    """Run ``program`` on the virtual machine and compare its knit graph with ``model``."""
    ex, violations = run_program(program.text, machine)
    v = Verification(violations=violations)
    if ex is None:
        return v
    graph = ex.resulting_knit_graph
    v.loops, v.passes = graph.loop_count, len(ex.carriage_passes)
    v.course_loops = [len(c) for c in graph.get_courses()]
    v.differences = compare(model, program, graph)
    ours = our_courses(model, program)
    if v.course_loops != ours:
        v.differences.append(f"loops per course {v.course_loops}, ours {ours}")
    return v
