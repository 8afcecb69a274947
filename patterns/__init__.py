"""Data package: the built-in pattern library (*.pattern files). See README.md."""
