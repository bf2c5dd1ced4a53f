"""The benchmarks behind ``apogee-ctl bench``: each figure a ratio against a baseline run in the
same process (scipy's ``solve_ivp``, RocketPy when installed, the Python flight computer).

Layer 7. Imports any layer below it (it measures them all); only :mod:`apogee_ctl.cli` imports it.
"""

__all__: list[str] = []
