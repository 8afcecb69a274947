"""Data package: the built-in stitch-type catalog (one TOML file per family). See README.md."""
