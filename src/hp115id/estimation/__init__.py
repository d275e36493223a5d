"""Derivative estimation: one module per method, one :class:`EstimationResult`.

Which methods take which models (``Method.models`` in :mod:`hp115id.estimation.methods`):

============  =====  ======  =========  ==============================================
method        paper  linear  nonlinear  the nonlinear path
============  =====  ======  =========  ==============================================
``oe``        yes    yes     yes        :mod:`~hp115id.estimation.output_error` on
                                        :mod:`~hp115id.estimation.record_models`
``fem``       yes    yes     yes        :mod:`~hp115id.estimation.filter_error`
``ekf``       yes    yes     yes        :mod:`~hp115id.estimation.model_kalman`
``ukf``       yes    yes     yes        :mod:`~hp115id.estimation.model_kalman`
``ee``        yes    (regressors)  no
``rls``       no     (regressors)  no
``ftr``       yes    yes     no
``fdoe``      yes    yes     no
``rftr``      yes    yes     no
``timevector`` yes   no      no
============  =====  ======  =========  ==============================================

"paper" is the HP 115's lateral model at a record's alpha
(:mod:`~hp115id.estimation.hp115_model`), "linear" a ``[models.NAME]`` section of coefficient
tables (:mod:`~hp115id.estimation.state_space`), "nonlinear" one written as its equations or
an :class:`hp115id.Model` (:mod:`hp115id.model`).
"""
