"""Utilities every room may use: atomic files, range checks, the BLAS thread pin."""
