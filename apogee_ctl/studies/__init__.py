"""Studies: the open-loop Monte Carlo and the runners that fly many flights (processes on this
machine or a Dask cluster).

Layer 3. Imports :mod:`apogee_ctl.model`, :mod:`apogee_ctl.numerics` and the leaves; a result's
``.plot()`` hands off to :mod:`apogee_ctl.plotting` inside the method. The closed-loop study
(:mod:`apogee_ctl.flight.study`) sits above, in the flight layer, and uses the runners from there.
"""

__all__: list[str] = []
