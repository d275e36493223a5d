"""Models of any aircraft: state and output equations written as expressions (or given as
Python functions), compiled with their exact Jacobians, integrated with their sensitivities.

- :mod:`~hp115id.model.expressions`: the expression language and its parser;
- :mod:`~hp115id.model.spec`: the ``[models.NAME]`` section of a nonlinear model;
- :mod:`~hp115id.model.graph`, :mod:`~hp115id.model.build`: the equations as one graph, their
  derivatives, the tape;
- :mod:`~hp115id.model.native`: a model's tape as machine code (llvmlite);
  :mod:`~hp115id.model.kernels`: RK4 with sensitivities and the filters' passes on it;
  :mod:`~hp115id.model.integrate` their numpy reference;
- :mod:`~hp115id.model.backend`, :mod:`~hp115id.model.functions`: evaluating a model written
  as equations or given as functions;
- :mod:`~hp115id.model.model`: :class:`Model`, what the rest of hp115id uses.

Names are imported on first use, so reading a pipeline file (which needs only
:mod:`~hp115id.model.spec`) does not import numpy.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

_EXPORTS = {"Model": "hp115id.model.model", "BoundRecord": "hp115id.model.model",
            "Linearization": "hp115id.model.model",
            "NonlinearModelSpec": "hp115id.model.spec",
            "is_nonlinear_section": "hp115id.model.spec"}
__all__ = ["BoundRecord", "Linearization", "Model", "NonlinearModelSpec", "is_nonlinear_section"]

if TYPE_CHECKING:  # pragma: no cover
    from hp115id.model.model import BoundRecord, Linearization, Model
    from hp115id.model.spec import NonlinearModelSpec, is_nonlinear_section


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'hp115id.model' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value
