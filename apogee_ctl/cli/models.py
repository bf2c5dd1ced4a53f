"""``apogee-ctl models``: the rockets, motors and logs shipped with the package."""
from __future__ import annotations

from apogee_ctl.model.shipped import models_dir, shipped_files, shipped_rockets

__all__ = ["add_parser", "run"]


def add_parser(sub):
    """Register the sub-command."""
    p = sub.add_parser("models", help="list the shipped rockets (usable by name in every command), motors and logs")
    p.add_argument("--path", action="store_true", help="print only the folder they are in")
    return p


def run(args) -> int:
    """Run the sub-command."""
    root = models_dir()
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
    return 0
