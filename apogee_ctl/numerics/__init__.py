"""Numerics: the one RK4 step and crossing finder, the compile cache, the float/CasADi maths.

Layer 1 (the floor). Imports nothing of the package but its leaves (``constants``, ``errors``).
Everything above integrates, compiles and takes maxima through these modules, never its own copy.
"""

__all__: list[str] = []
