"""yarn-gen: yarn curves from a stitch mesh (paper 4, 4.3 to 4.5, 6.2)."""
