"""tessellate: a labelled input mesh in, a stitch mesh out (paper sections 4, 4.1 and 5.2)."""
