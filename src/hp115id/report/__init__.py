"""Figures and reports, built only from result files written by the pipeline stages."""
