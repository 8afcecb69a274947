"""Numerics shared by several stages: polygon-mesh topology and parity solving (topology),
triangle pairing (quads), mean value coordinates over polygons and faces (mvc), Catmull-Clark
subdivision and the surface map (subdivision), walks on triangle surfaces (surface_walk), the
modified conjugate gradient solver, compiled with a pluggable product and as a reference (mcg),
and input generators. Imports no stage."""
