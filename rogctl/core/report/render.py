"""A small table model and its two renderings: Markdown and booktabs LaTeX (DESIGN §10).

A :class:`ReportTable` holds one or more :class:`Tabular` panels; a panel has typed
:class:`Column` s (how a cell is formatted) and rows, where a :class:`Section` row is a group heading
(the paper's "Privileged methods" rows). LaTeX panels use exactly one ``\\toprule``, ``\\midrule``
and ``\\bottomrule`` each: sections are separated by ``\\addlinespace``, column groups by
``\\cmidrule``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from rogctl.core.report.stats import Difference, Estimate

DASH = "–"


@dataclass(frozen=True)
class Column:
    """``kind``: 'text' (as is), 'est' (mean [lo, hi]), 'diff' (signed est), 'int', 'num' (a float),
    'signed' (a float with its sign).
    ``group`` spans adjacent columns in the LaTeX header and prefixes the label in Markdown."""

    label: str
    kind: str = "est"
    group: str = ""
    digits: int = 1
    align: str = ""  # LaTeX/Markdown alignment l | c | r; default: l for text, r otherwise

    @property
    def alignment(self) -> str:
        return self.align or ("l" if self.kind == "text" else "r")


@dataclass(frozen=True)
class Section:
    label: str


@dataclass
class Tabular:
    columns: list[Column]
    rows: list[list | Section] = field(default_factory=list)
    panel: str = ""  # panel heading, e.g. "(a) Takeover phase"


@dataclass
class ReportTable:
    name: str
    title: str
    caption: str
    tabulars: list[Tabular]
    notes: list[str] = field(default_factory=list)


# ------------------------------------------------------------------------------------------------------
# cells
# ------------------------------------------------------------------------------------------------------
def _num(x: float, digits: int, signed: bool = False) -> str:
    if x is None or not math.isfinite(x):
        return DASH
    text = f"{x:+.{digits}f}" if signed else f"{x:.{digits}f}"
    return "0.0" if text in ("-0.0", "+0.0") and signed else text.replace("-", "−")


def format_cell(value, column: Column, latex: bool = False) -> str:
    if value is None:
        return "--" if latex else DASH
    if isinstance(value, Estimate):
        if not value.defined:
            return "--" if latex else DASH
        signed = column.kind == "diff" or isinstance(value, Difference)
        mean = _num(value.mean, column.digits, signed)
        ci = f"[{_num(value.lo, column.digits)}, {_num(value.hi, column.digits)}]"
        if value.lo == value.hi:
            ci = f"[n={value.n}]" if value.n <= 1 else ci
        if latex:
            return f"{latex_escape(mean)} {{\\scriptsize {latex_escape(ci)}}}"
        return f"{mean} {ci}"
    if column.kind == "int":
        text = str(int(value))
    elif column.kind in ("num", "signed"):
        text = _num(float(value), column.digits, signed=column.kind == "signed")
    else:
        text = str(value)
    indent = text.startswith("  ")  # an indented sub-row label ("  with vehicle")
    text = text.strip() if indent else text
    if latex:
        return ("\\quad " if indent else "") + latex_escape(text)
    return ("&emsp;" if indent else "") + text.replace("|", "\\|")


# ------------------------------------------------------------------------------------------------------
# Markdown
# ------------------------------------------------------------------------------------------------------
def to_markdown(table: ReportTable) -> str:
    lines = [f"# {table.title}", "", table.caption, ""]
    for tab in table.tabulars:
        if tab.panel:
            lines += [f"**{tab.panel}**", ""]
        # Markdown has one header row: a group prefixes its numeric columns' labels ("id DS").
        labels = [c.label if c.kind == "text" else f"{c.group} {c.label}".strip() for c in tab.columns]
        lines.append("| " + " | ".join(labels) + " |")
        lines.append("|" + "|".join({"l": ":---", "c": ":---:", "r": "---:"}[c.alignment] for c in tab.columns) + "|")
        for row in tab.rows:
            if isinstance(row, Section):
                lines.append("| " + " | ".join([f"*{row.label}*"] + [""] * (len(tab.columns) - 1)) + " |")
            else:
                assert len(row) == len(tab.columns), (table.name, row)
                lines.append("| " + " | ".join(format_cell(v, c) for v, c in zip(row, tab.columns)) + " |")
        lines.append("")
    if table.notes:
        lines += [f"- {note}" for note in table.notes] + [""]
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------------------
# LaTeX (booktabs)
# ------------------------------------------------------------------------------------------------------
_LATEX = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
    "<": r"$<$",  # in text mode the default (OT1) font prints < and > as ¡ and ¿
    ">": r"$>$",
    "−": "$-$",
    "–": "--",
    "Δ": r"$\Delta$",
    "≤": r"$\le$",
    "≥": r"$\ge$",
    "×": r"$\times$",
    "·": r"$\cdot$",
    "→": r"$\rightarrow$",
    "±": r"$\pm$",
}


def latex_escape(text: str) -> str:
    return "".join(_LATEX.get(ch, ch) for ch in str(text))


def _group_header(columns: list[Column]) -> list[str]:
    """The \\multicolumn group line and its \\cmidrule's, or [] when no column has a group."""
    if not any(c.group for c in columns):
        return []
    cells, rules, i = [], [], 0
    while i < len(columns):
        j = i
        while j + 1 < len(columns) and columns[j + 1].group == columns[i].group:
            j += 1
        span, group = j - i + 1, columns[i].group
        if group:
            cells.append(f"\\multicolumn{{{span}}}{{c}}{{{latex_escape(group)}}}")
            rules.append(f"\\cmidrule(lr){{{i + 1}-{j + 1}}}")
        else:
            cells += [""] * span
        i = j + 1
    return [" & ".join(cells) + r" \\", " ".join(rules)]


def to_latex(table: ReportTable) -> str:
    lines = [
        f"% {table.title} -- generated by `rogctl report`; needs \\usepackage{{booktabs}}",
        r"\begin{table}[t]",
        r"\centering",
        r"\small",
    ]
    for k, tab in enumerate(table.tabulars):
        if k:
            lines.append(r"\par\medskip")
        if tab.panel:
            lines.append(f"\\textbf{{{latex_escape(tab.panel)}}}\\par\\smallskip")
        spec = "".join(c.alignment for c in tab.columns)
        lines += [f"\\begin{{tabular}}{{@{{}}{spec}@{{}}}}", r"\toprule"]
        lines += _group_header(tab.columns)
        lines.append(" & ".join(latex_escape(c.label) for c in tab.columns) + r" \\")
        lines.append(r"\midrule")
        first = True
        for row in tab.rows:
            if isinstance(row, Section):
                if not first:
                    lines.append(r"\addlinespace")
                lines.append(f"\\multicolumn{{{len(tab.columns)}}}{{@{{}}l}}{{\\textit{{{latex_escape(row.label)}}}}} \\\\")
            else:
                lines.append(" & ".join(format_cell(v, c, latex=True) for v, c in zip(row, tab.columns)) + r" \\")
            first = False
        lines += [r"\bottomrule", r"\end{tabular}"]
    lines += [f"\\caption{{{latex_escape(table.caption)}}}", f"\\label{{tab:rogctl-{table.name.replace('_', '-')}}}", r"\end{table}"]
    lines += [f"% note: {' '.join(note.split())}" for note in table.notes]
    return "\n".join(lines) + "\n"
