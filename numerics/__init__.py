"""Numerics shared by several stages: polygon-mesh topology and parity solving (topology),
triangle pairing (quads), mean value coordinates (mvc) and input generators. Later issues add
subdivision, splines and sparse solvers here. Imports no stage."""
