"""Reports of a run: report.md, its figures, and the results blocks in docs/results.md."""
