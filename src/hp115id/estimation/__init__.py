"""Derivative estimation: one module per method, one :class:`EstimationResult`."""
