"""The report as frozen data: sections, plots, warnings, and its JSON and text forms."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from apogee_ctl.jsonsafe import json_safe
from apogee_ctl.output import write_json
from .figures import fmt, render, template_keys

__all__ = ["SCHEMA", "SECTIONS", "OPTIONAL_SECTIONS", "Plot", "Section", "ReportWarning", "Report"]

SCHEMA = "apogee_ctl.report/1"
SECTIONS = ("nominal", "stability", "optimal", "design", "montecarlo")
#: Sections a report holds when the rocket has what they study (``recovery``: ``[[recovery]]`` devices).
OPTIONAL_SECTIONS = ("recovery",)


@dataclass(frozen=True)
class Plot:
    """One image of a section: a PNG file and its caption (a template, like warnings)."""

    name: str
    path: str
    caption: str


@dataclass(frozen=True)
class Section:
    """One part of the report.

    Attributes
    ----------
    name : str
        One of :data:`SECTIONS` or :data:`OPTIONAL_SECTIONS`.
    title : str
    available : bool
        False when the analysis failed; ``figures['<name>_reason']`` then says why.
    keys : tuple of str
        The figures shown in the section's table, in order.
    labels : dict
        Row label of each key (units in the label).
    plots : tuple of Plot
    notes : tuple of str
        Sentences shown under the table (templates).
    data : dict
        The numbers behind the plots (JSON-ready lists).
    summary : str
        One line for the text summary (template).
    """

    name: str
    title: str
    available: bool
    keys: tuple
    labels: dict
    plots: tuple = ()
    notes: tuple = ()
    data: dict = field(default_factory=dict)
    summary: str = ""


@dataclass(frozen=True)
class ReportWarning:
    """A figure out of its recommended range, in plain words (``text`` is a template)."""

    code: str
    text: str


@dataclass(frozen=True)
class Report:
    """The flight-readiness report of one rocket file.

    Attributes
    ----------
    headline : str
        The first line (template): ready, check the warnings, or unstable.
    stable : bool
        Static margin >= 0 at every instant checked (pad, burnout, along the flight).
    figures : dict
        Every number shown, by key (SI units; the key names the unit).
    warnings : tuple of ReportWarning
    sections : tuple of Section
    out_dir : str
        Where the plots were written.
    """

    headline: str
    stable: bool
    figures: dict
    warnings: tuple
    sections: tuple
    out_dir: str

    def section(self, name: str) -> Section:
        """The section called ``name``."""
        for s in self.sections:
            if s.name == name:
                return s
        raise KeyError(name)

    def text(self, key: str) -> str:
        """A figure as printed."""
        return fmt(key, self.figures[key])

    def to_dict(self) -> dict:
        """JSON-ready: figures (NaN as null), headline and warnings as templates and as text."""
        fig = {k: json_safe(v) for k, v in self.figures.items()}
        return {
            "schema": SCHEMA,
            "headline": render(self.headline, self.figures),
            "headline_template": self.headline,
            "stable": self.stable,
            "figures": fig,
            "warnings": [{"code": w.code, "text": render(w.text, self.figures), "template": w.text,
                          "keys": template_keys(w.text)} for w in self.warnings],
            "sections": [{"name": s.name, "title": s.title, "available": s.available, "keys": list(s.keys),
                          "labels": s.labels, "notes": [render(n, self.figures) for n in s.notes],
                          "plots": [{"name": p.name, "file": Path(p.path).name,
                                     "caption": render(p.caption, self.figures)} for p in s.plots],
                          "data": json_safe(s.data)} for s in self.sections],
        }

    def write_json(self, path) -> Path:
        """Write :meth:`to_dict` to ``path``."""
        path = Path(path)
        write_json(path, self.to_dict())
        return path

    def summary_lines(self) -> list[str]:
        """The one-screen text summary (the headline first)."""
        f, t = self.figures, self.text
        lines = [render(self.headline, f), f"rocket {t('rocket')} ({t('model_file')}), target {t('target_m')} m"]
        for s in self.sections:
            if not s.available:
                lines.append(f"{s.title}: NOT AVAILABLE ({t(s.name + '_reason')})")
                if s.summary:
                    lines.append("  " + render(s.summary, f))
                continue
            lines.append(f"{s.title}: " + render(s.summary, f))
        if self.warnings:
            lines.append(f"warnings ({len(self.warnings)}):")
            lines += ["  - " + render(w.text, f) for w in self.warnings]
        else:
            lines.append("no warnings")
        return lines
