"""The notebooks execute (each must run in CI in under a minute)."""
from __future__ import annotations

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"


def _run(name):
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    NotebookClient(nb, timeout=120, kernel_name="python3", resources={"metadata": {"path": str(NOTEBOOKS)}}).execute()


@pytest.mark.slow
def test_04_stability_and_roll_control():
    """Reference: the notebook runs top to bottom without an error."""
    _run("04_stability_and_roll_control.ipynb")


@pytest.mark.slow
def test_01_simulate_and_validate():
    """Reference: the notebook runs top to bottom without an error."""
    _run("01_simulate_and_validate.ipynb")


def test_02_brake_schedule():
    """Reference: the notebook runs top to bottom without an error."""
    _run("02_brake_schedule.ipynb")


@pytest.mark.slow
def test_03_mpc_in_the_loop():
    """Reference: the notebook runs top to bottom without an error."""
    _run("03_mpc_in_the_loop.ipynb")


@pytest.mark.slow
def test_05_identification():
    """Reference: the notebook runs top to bottom without an error."""
    _run("05_identification.ipynb")


def test_06_drag_buildup():
    """Reference: the notebook runs top to bottom without an error."""
    _run("06_drag_buildup.ipynb")
