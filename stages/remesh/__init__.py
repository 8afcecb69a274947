"""The ``remesh`` stage: any manifold polygon mesh (a garment from a cloth simulator or a
modeller) remeshed into knitting rows along a time function, written as a labelled mesh that
tessellate takes as it is (in place of label)."""
