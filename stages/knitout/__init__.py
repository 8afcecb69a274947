"""knitout: machine knitting instructions (knitout) from a stitch mesh, verified on a virtual
V-bed machine (knitout-interpreter)."""
