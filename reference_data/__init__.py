"""Packaged literature reference values (see README.md here); read them via cavitybench.analysis.literature."""
