"""The stitchmesh file schema (formats/SCHEMA.md is the contract): versioned HDF5 stage files,
their in-memory form, validation, and VTK views for ParaView. Imports no stage."""

from stitchmesh.formats.schema import (EDGE_COURSE, EDGE_UNLABELLED, EDGE_WALE, FLAG_CABLE,
                                       FLAG_MISMATCH, FLAG_SEAM, KINDS, SCHEMA_NAME,
                                       SCHEMA_VERSION)
from stitchmesh.formats.mesh import KnitMesh, YarnSet
from stitchmesh.formats.hdf5 import StageFile, read_stage_file, write_stage_file

__all__ = ["EDGE_COURSE", "EDGE_UNLABELLED", "EDGE_WALE", "FLAG_CABLE", "FLAG_MISMATCH",
           "FLAG_SEAM", "KINDS", "SCHEMA_NAME", "SCHEMA_VERSION", "KnitMesh", "YarnSet",
           "StageFile", "read_stage_file", "write_stage_file"]
