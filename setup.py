"""Packaging beyond pyproject.toml: the top-level ``models/`` folder (rockets, motors, tables,
logs; data only) installed as the package data ``apogee_ctl/data``, so an installed package finds
its shipped models (``apogee_ctl/model/shipped.py``). Everything else is in pyproject.toml."""
from setuptools import find_packages, setup

setup(
    packages=find_packages(include=["apogee_ctl*"]) + ["apogee_ctl.data"],
    package_dir={"apogee_ctl.data": "models"},
    package_data={"apogee_ctl.fc_export": ["c/*.c", "c/*.h", "c/replay_m4/*"],
                  "apogee_ctl.data": ["*.toml", "*.md", "motors/*", "data/*", "logs/*", "weather/*", "designs/*", "presets/*"]},
)
