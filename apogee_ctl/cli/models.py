"""``apogee-ctl models``: the rockets, motors and logs shipped with the package."""
from __future__ import annotations

from apogee_ctl.model.shipped import models_dir, shipped_files, shipped_rockets

__all__ = ["add_parser", "list_motors", "run"]


def add_parser(sub):
    """Register the sub-command."""
    p = sub.add_parser("models", help="list the shipped rockets (usable by name in every command), motors and logs")
    p.add_argument("--path", action="store_true", help="print only the folder they are in")
    p.add_argument("--motors", action="store_true",
                   help="list every motor (shipped and $APOGEE_CTL_MOTORS): impulse class, total impulse, "
                        "burn time, total mass")
    return p


def list_motors() -> int:
    """Print the motor library, one motor a line."""
    from apogee_ctl.model.motorlib import impulse_class, library
    notes = []
    motors = library(notes=notes)
    print(f"{'motor':<22} {'maker':<10} {'class':>5} {'impulse':>10} {'burn':>7} {'mass':>8}  file")
    for m in sorted(motors, key=lambda m: (m.total_impulse_Ns, m.eng.name)):
        e = m.eng
        where = m.path.name if m.shipped else str(m.path)
        print(f"{e.name[:22]:<22} {e.manufacturer[:10]:<10} {impulse_class(m.total_impulse_Ns):>5} "
              f"{m.total_impulse_Ns:8.1f}Ns {m.burn_time_s:6.2f}s {e.total_mass_kg:7.3f}kg  {where}")
    for n in notes:
        print(n)
    print(f"{len(motors)} motors ({sum(m.shipped for m in motors)} shipped)")
    return 0


def run(args) -> int:
    """Run the sub-command."""
    root = models_dir()
    if getattr(args, "motors", False):
        return list_motors()
    if args.path:
        print(root)
        return 0
    rockets = shipped_rockets()
    w = max(len(r.name) for r in rockets)
    example = next((r.name for r in rockets if r.name == "roro1_airbrakes"), rockets[0].name)
    print(f"rockets (in {root}; give the name in place of a file, e.g. 'apogee-ctl report {example}'):")
    for r in rockets:
        print(f"  {r.name:<{w}}  {r.description or r.title}")
    presets = shipped_rockets(rockets=False)
    if presets:
        print("dispersion presets (--dispersion):")
        for r in presets:
            print(f"  {r.path.name}")
    for folder, what in (("motors", "motors"), ("logs", "flight logs"), ("data", "tables"), ("weather", "weather")):
        files = shipped_files(folder)
        if files:
            print(f"{what} ({folder}/):")
            for f in files:
                print(f"  {f.name}")
            if folder == "motors":
                print("  (every motor with its impulse class: apogee-ctl models --motors)")
    return 0
