"""Default stitch types of a fresh stitch mesh (paper 4.2, 4.3, Table 1).

Plain faces are knit (``k``); faces whose bottom course edges all lie on the border are
``cast-on`` and faces whose top edges all lie on the border ``bind-off`` (a face that is both is
cast-on). Increases and decreases get a knit type that mirrors across the face: next to the left
wale edge ``yk`` (the new loop towards the seam) and ``d21k``, next to the right ``ky`` and
``d12k``; three-way ones are ``kyk`` and ``d213k`` (the centre loop on top). Faces at an apex
(no bottom or no top course edge) start or end a column of stitches: ``cast-on`` and
``bind-off``. The pattern stage changes any of these.
"""

from __future__ import annotations

import numpy as np

from stitchmesh.stages.tessellate.layout import LEFT

NAMES = ["k", "cast-on", "bind-off", "yk", "ky", "kyk", "d21k", "d12k", "d213k"]
_CODE = {name: i for i, name in enumerate(NAMES)}


def default_types(bottom: np.ndarray, top: np.ndarray, end: np.ndarray,
                  bottom_on_border: np.ndarray, top_on_border: np.ndarray) -> np.ndarray:
    """(F,) int16 codes into NAMES.

    bottom, top: (F,) int counts of course edges; end: (F,) int8 LEFT/RIGHT/0, the end of the row
    an increase or decrease was placed from; *_on_border: (F,) bool, every edge of that side lies
    on the border.
    """
    code = np.full(len(bottom), _CODE["k"], dtype=np.int16)
    left = end == LEFT
    inc2 = (bottom == 1) & (top == 2)
    dec2 = (bottom == 2) & (top == 1)
    code[inc2] = np.where(left[inc2], _CODE["yk"], _CODE["ky"])
    code[dec2] = np.where(left[dec2], _CODE["d21k"], _CODE["d12k"])
    code[(bottom == 1) & (top == 3)] = _CODE["kyk"]
    code[(bottom == 3) & (top == 1)] = _CODE["d213k"]
    plain = (bottom == 1) & (top == 1)
    code[plain & top_on_border] = _CODE["bind-off"]
    code[plain & bottom_on_border] = _CODE["cast-on"]
    code[top == 0] = _CODE["bind-off"]
    code[bottom == 0] = _CODE["cast-on"]
    return code
