"""The stage errors that name faces share one base (issue 30 item 3): FacesError."""

from __future__ import annotations

import pytest

from stitchmesh.errors import FacesError, LabelError, StitchMeshError, TessellateError
from stitchmesh.stages.remesh.kernel import RemeshError


@pytest.mark.parametrize("cls", [LabelError, TessellateError, RemeshError])
def test_each_face_error_keeps_its_faces_and_its_message(cls):
    err = cls("no rows here", faces=(4, 9), path="m.obj", element="face 4", fix="cut it")
    assert isinstance(err, FacesError) and isinstance(err, StitchMeshError)
    assert err.faces == [4, 9] and err.exit_code == 2
    assert str(err) == "m.obj: face 4: no rows here\n  fix: cut it"
    assert cls("plain").faces == []
