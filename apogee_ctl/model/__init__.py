"""The rocket, written once: the rocket file, geometry, aerodynamics, motor, atmosphere and
weather, the CasADi flight model ``f(t, x, u, p)`` and its outputs, the reduced models, the
simulator, the plausibility checks, the spreads of the rocket file and the shipped data.

Layer 2. Imports :mod:`apogee_ctl.numerics` and the leaves. One arrow runs up, on purpose: a
result's ``.plot()`` (e.g. :meth:`~apogee_ctl.model.simulate.FlightResult.plot`) imports
:mod:`apogee_ctl.plotting` inside the method, so that the model never loads matplotlib unless a
plot is asked for and every plot still lives in the plotting layer.
"""

__all__: list[str] = []
