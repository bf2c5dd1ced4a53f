"""Design for reachability: the plates, the ballast and the motor that keep the target inside the
brake envelope of the rocket's dispersed flights (:mod:`.envelope`: what each flight needs;
:mod:`.search`: the smallest change that reaches a requested share, and the motor table).

Floor 5 (beside :mod:`apogee_ctl.identify`). Imports the flight layer (the full-brake edge and the
study presets), the studies' runners, the model, the numerics and the leaves; the report and the
command line import it.
"""

__all__: list[str] = []
