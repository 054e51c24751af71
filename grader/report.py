"""Grades as text: the rubric table a terminal shows."""

from __future__ import annotations

import textwrap

from forcelab import manifest
from grader.rubric import TITLES, Grade


def rubric_table(grade: Grade, details: bool = True, width: int = 100) -> str:
    rubric = manifest.get(grade.assignment)
    lines = [f"{'criterion':<26}{'score':>8}{'max':>6}", "-" * 40]
    for name in rubric.criterion_names:
        result = grade.criteria.get(name)
        if result is None:
            continue
        lines.append(f"{TITLES[name]:<26}{result.score:>8.2f}{result.max:>6.0f}")
        if details:
            for note in result.notes:
                lines.extend(textwrap.wrap(f"note: {note}", width, initial_indent="    ", subsequent_indent="      "))
            for check in result.checks:
                mark = "ok " if check.score >= check.max - 1e-9 else ("~  " if check.score > 0 else "X  ")
                head = f"  {mark}{check.name} ({check.score:g}/{check.max:g}): "
                lines.extend(textwrap.wrap(head + check.message, width, subsequent_indent="       "))
    lines.append("-" * 40)
    lines.append(f"{'total':<26}{grade.total:>8.2f}{rubric.max_total:>6.0f}")
    return "\n".join(lines)
