"""mesh-relax: relax the stitch mesh on the subdivision surface (paper 6.1)."""
