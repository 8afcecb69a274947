"""pattern: stitch types, text patterns, cables and edits on a stitch mesh (paper 4.2, 4.5, 5.3)."""
