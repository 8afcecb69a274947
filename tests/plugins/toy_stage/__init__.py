"""A toy stage from "another package": it scales a stitch mesh about its centroid. The suite
puts this folder on PYTHONPATH to show that a stage is its own folder plus one registration
line (toy_stage-0.1.dist-info/entry_points.txt stands for what pip writes from the line in the
package's pyproject.toml)."""
