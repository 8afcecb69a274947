"""Where the increases and decreases of a stitch row go (paper 5.2, Fig. 12).

A stitch row with p stitches below and q above has min(p, q) faces (one face when either is 0,
at an apex). Each face takes one edge on each side plus its share of the |q - p| extra edges on
the larger side, at most two more (1-3 and 3-1 faces). Extras are placed next to the face's wale
edges so that they line up into seams on consecutive rows: split between the left and the right
end, the odd one going to the end that has had fewer in this input face so far (the left on a
tie); all at one end when only that end's wale edge is marked as a seam.
"""

from __future__ import annotations

import numpy as np

LEFT = 1
RIGHT = 2


class Balance:
    """Extras placed so far at each end of one input face."""

    def __init__(self) -> None:
        self.left = 0
        self.right = 0

    def split(self, extra: int, left_seam: bool, right_seam: bool) -> tuple[int, int]:
        if left_seam and not right_seam:
            return extra, 0
        if right_seam and not left_seam:
            return 0, extra
        half, odd = divmod(extra, 2)
        if odd and self.left <= self.right:
            return half + 1, half
        return half, half + odd


def row_faces(p: int, q: int, left_seam: bool = False, right_seam: bool = False,
              balance: Balance | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(bottom counts, top counts, end) of the faces of one stitch row, left to right.

    end: (k,) int8 LEFT or RIGHT for faces that carry extras placed from that end, 0 otherwise.
    Requires max(p, q) <= 3 min(p, q), or max(p, q) <= 3 when one of them is 0.
    """
    balance = balance or Balance()
    if p == 0 or q == 0:
        return (np.array([p]), np.array([q]),
                np.array([0], dtype=np.int8))
    k = min(p, q)
    extra = abs(q - p)
    add = np.zeros(k, dtype=np.int64)
    end = np.zeros(k, dtype=np.int8)
    for layer in range(2):
        n_layer = min(extra, k)
        if n_layer == 0:
            break
        left, right = balance.split(n_layer, left_seam, right_seam)
        balance.left += left
        balance.right += right
        add[:left] += 1
        end[:left] = LEFT
        if right:
            add[k - right:] += 1
            end[k - right:] = RIGHT
        extra -= left + right
    ones = np.ones(k, dtype=np.int64)
    if q > p:
        return ones, ones + add, end
    return ones + add, ones, end
