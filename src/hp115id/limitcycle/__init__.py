"""Limit cycles of the Dutch roll: the paper's averaging method, exact periodic orbits,
continuation in alpha, and the sqrt(3) extrapolation of growing records."""
