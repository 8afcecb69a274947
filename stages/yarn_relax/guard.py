"""The pull-through guard of yarn-relax (paper 6.3): each step's candidate segment pairs are
tested by numerics.pullthrough, unless their safe bounds from an earlier test still hold; a
step that would pull a yarn through another is cut. Lengths in yarn radii.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from stitchmesh.numerics import pullthrough as pt
from stitchmesh.numerics.yarn_contact import CurveSamples
from stitchmesh.numerics.yarn_energy import DIAMETER, YarnTopology
from stitchmesh.stages.yarn_relax.spec import STAGE


@dataclass
class GuardReport:
    """One step: candidate pairs, those tested, those skipped through safe bounds, sphere
    tests made, pairs that would pull through, and the fraction of the step allowed."""

    candidates: int = 0
    tested: int = 0
    skipped: int = 0
    sphere_tests: int = 0
    hits: int = 0
    fraction: float = 1.0


@dataclass
class PullThroughGuard:
    """controls (C, 4) the curve segments' control points; seg_yarn, seg_arc (C,); the yarn
    lengths and closed flags of the topology; resolution and exclusion in radii; safe_bounds:
    skip pairs whose bounds hold; margin: added to the broad phase's reach (0: pairs whose
    centre lines could meet in the step; a diameter: also every pair in contact, as the
    paper tests). Keeps, per pair tested, the motion its two segments may
    still make (budgets), keyed by first * C + second."""

    controls: np.ndarray
    seg_yarn: np.ndarray
    seg_arc: np.ndarray
    yarn_length: np.ndarray
    closed: np.ndarray
    resolution: float
    exclusion: float
    safe_bounds: bool = True
    margin: float = 0.0
    keys: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    budget_a: np.ndarray = field(default_factory=lambda: np.zeros(0))
    budget_b: np.ndarray = field(default_factory=lambda: np.zeros(0))
    _pending: tuple | None = None
    candidates: pt.CandidateList | None = None

    def __post_init__(self):
        if self.candidates is None:
            self.candidates = pt.CandidateList(self.controls, self.seg_yarn, self.seg_arc,
                                               self.yarn_length, self.closed, self.exclusion,
                                               self.margin, self.resolution)

    @classmethod
    def for_yarns(cls, topo: YarnTopology, samples: CurveSamples, params):
        """The guard for the yarns of ``topo``; ``params``: the [yarn-relax] parameters (the
        kernel's Params or a mapping of them all)."""
        params = STAGE.params(params)
        controls = samples.segment_controls
        start = controls[:, 1]
        margin = DIAMETER if params.pullthrough_pairs == "contact" else 0.0
        return cls(controls, topo.yarn[start], topo.arc[start], topo.yarn_length, topo.closed,
                   float(params.pullthrough_resolution), float(params.contact_exclusion),
                   bool(params.safe_bounds), margin)

    def limit(self, X: np.ndarray, dX: np.ndarray) -> tuple[np.ndarray, GuardReport]:
        """(the step dX (P, 3) cut where a pair would pull through, its report). Call
        commit() with the fraction of it finally taken."""
        C = len(self.controls)
        pairs = self.candidates.pairs(X, dX)
        keys = pairs[:, 0] * C + pairs[:, 1]
        motion = np.linalg.norm(dX, axis=1)[self.controls].max(axis=1)       # (C,)
        budget_a = np.full(len(pairs), -1.0)
        budget_b = np.full(len(pairs), -1.0)
        if len(self.keys) and len(keys):
            at = np.clip(np.searchsorted(self.keys, keys), 0, len(self.keys) - 1)
            known = self.keys[at] == keys
            budget_a[known] = self.budget_a[at[known]]
            budget_b[known] = self.budget_b[at[known]]
        skip = (self.safe_bounds & (motion[pairs[:, 0]] <= budget_a)
                & (motion[pairs[:, 1]] <= budget_b))
        test = np.flatnonzero(~skip)
        hit, t_hit, ba, bb, tests = pt.test_pairs(X, dX, self.controls, pairs[test],
                                                  self.resolution)
        budget_a[test], budget_b[test] = ba, bb
        fraction = 1.0
        if hit.any():
            fraction = 0.5 * float(t_hit[hit].min())
        order = np.argsort(keys)
        self._pending = (keys[order], budget_a[order], budget_b[order], motion, pairs[order],
                         skip[order])
        report = GuardReport(len(pairs), len(test), int(skip.sum()), int(tests.sum()),
                             int(hit.sum()), fraction)
        return dX * fraction, report

    def commit(self, fraction: float) -> None:
        """``fraction`` of the step given to limit() was taken. A pair tested in it keeps its
        whole bound (every state of the step lies inside its spheres, whose gap the bound
        halves); a skipped pair spends its segments' motion."""
        keys, ba, bb, motion, pairs, skipped = self._pending
        self.keys = keys
        self.budget_a = ba - skipped * (fraction * motion[pairs[:, 0]])
        self.budget_b = bb - skipped * (fraction * motion[pairs[:, 1]])
        self._pending = None
