"""Control: the brake problem and its optimal control, the MPC, the estimator, sensor health,
the linearised pitch and roll models and the aileron controller.

Layer 3. Imports :mod:`apogee_ctl.model`, :mod:`apogee_ctl.numerics` and the leaves; a result's
``.plot()`` hands off to :mod:`apogee_ctl.plotting` inside the method (as in the model layer).
"""

__all__: list[str] = []
