"""``results.csv`` of a sweep: one row per scenario, the same bytes wherever the rows ran.

Numbers are written as Python's shortest round-trip text (``repr``), so a value read back and
given to ``simulate -p`` is the value that ran; infinity is ``inf``; an empty cell is a value
that does not exist (nan: no second follower, a settle time past the duration) or a column
that does not apply (a condition without a formation, the measurements of a refused sample).
"""
from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Dict, List, Sequence

from formation_control.sweep.evaluate import CONDITIONS, SweepRow
from formation_control.sweep.space import VaryRange

#: The columns after ``sample`` and the varied parameters, in order.
VERDICT_COLUMNS = (('cond_5',) + tuple('cond_' + eq.strip('()') for eq in CONDITIONS)
                   + ('slot_check', 'verdict'))
MEASURED_COLUMNS = ('b_D', 'b_e_theta', 'T_D', 'max_D_final', 'max_D_after_settle',
                    'D_after_settle_over_b_D', 'D_bound_held', 'D_broken_until',
                    'e_theta_bound_held', 'e_theta_broken_until', 'violation_steps',
                    'first_violation_time', 'clamped_steps', 'min_separation',
                    'T_D_rearmed', 'D_rearmed_held', 'D_after_rearmed_over_b_D')


def header(ranges: Sequence[VaryRange]) -> List[str]:
    """The column names: ``sample``, each varied parameter by its dotted name, the verdicts,
    the measurements, ``reason``."""
    return (['sample'] + [r.name for r in ranges] + list(VERDICT_COLUMNS)
            + list(MEASURED_COLUMNS) + ['reason'])


def number(value: float) -> str:
    """A float cell: shortest round-trip text, ``inf``/``-inf``, empty for nan."""
    if math.isnan(value):
        return ''
    if math.isinf(value):
        return 'inf' if value > 0 else '-inf'
    return repr(float(value))


def cells(row: SweepRow) -> List[str]:
    """One row's cells in :func:`header` order."""
    out = [str(row.sample)] + [number(v) for v in row.values]
    out += ([row.verdicts.cond_5] + list(row.verdicts.conditions)
            + [row.verdicts.slot_check, row.verdicts.overall])
    m = row.measured
    if m is None:
        out += [''] * len(MEASURED_COLUMNS)
    else:
        out += [number(m.b_D), number(m.b_e_theta), number(m.T_D), number(m.max_D_final),
                number(m.max_D_after_settle), number(m.D_ratio), m.D_bound_held,
                number(m.D_broken_until), m.e_theta_bound_held,
                number(m.e_theta_broken_until), str(m.violation_steps),
                number(m.first_violation_time), str(m.clamped_steps),
                number(m.min_separation), number(m.T_D_rearmed), m.D_rearmed_held,
                number(m.D_rearmed_ratio)]
    return out + [row.reason]


def render(ranges: Sequence[VaryRange], rows: Sequence[SweepRow]) -> str:
    """The whole table as text (``\\n`` line ends)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator='\n')
    writer.writerow(header(ranges))
    for row in rows:
        writer.writerow(cells(row))
    return buffer.getvalue()


def write(path: Path, ranges: Sequence[VaryRange], rows: Sequence[SweepRow]) -> None:
    """Write ``results.csv`` whole (a temporary file renamed over it)."""
    partial = path.with_name(path.name + '.partial')
    try:
        partial.write_text(render(ranges, rows))
        partial.replace(path)
    finally:
        partial.unlink(missing_ok=True)     # nothing half-written is left behind


def read(path: Path) -> List[Dict[str, str]]:
    """The rows of a ``results.csv`` as dicts of cells (for tests and later analysis)."""
    with path.open(newline='') as handle:
        return list(csv.DictReader(handle))
