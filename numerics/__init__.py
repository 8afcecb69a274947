"""Numerics shared by several stages: polygon-mesh topology, input generators, and (in later
issues) mean value coordinates, subdivision, splines and sparse solvers. Imports no stage."""
