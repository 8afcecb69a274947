"""Pipeline stages. Each stage is its own executable (``stitchmesh-<stage>``) that reads one
file and writes one; no stage imports another."""
