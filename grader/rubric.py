"""The lab's rubric (read from :mod:`forcelab.manifest`), and the result types every check returns."""

from __future__ import annotations

import dataclasses

from forcelab import manifest

# The lab text's rubric, from the lab manifest: criterion -> points. All 100 points are scored automatically.
CRITERIA = manifest.LAB07.points
TITLES = manifest.LAB07.titles
MAX_TOTAL = manifest.LAB07.max_total


@dataclasses.dataclass
class CheckResult:
    name: str
    score: float
    max: float
    message: str

    def as_dict(self) -> dict:
        return {"name": self.name, "score": float(self.score), "max": float(self.max), "message": self.message}


@dataclasses.dataclass
class CriterionResult:
    name: str
    max: float
    checks: list[CheckResult] = dataclasses.field(default_factory=list)
    notes: list[str] = dataclasses.field(default_factory=list)
    seconds: float = 0.0
    figures: dict = dataclasses.field(default_factory=dict)  # traces kept for feedback plots (not in JSON)

    @property
    def score(self) -> float:
        return round(min(self.max, sum(check.score for check in self.checks)), 3)

    @property
    def passed(self) -> bool:
        return self.score >= self.max - 1e-9

    def as_dict(self) -> dict:
        return {
            "score": float(self.score),
            "max": float(self.max),
            "checks": [check.as_dict() for check in self.checks],
            "notes": list(self.notes),
        }


@dataclasses.dataclass
class Grade:
    criteria: dict[str, CriterionResult]
    isolation: dict = dataclasses.field(default_factory=dict)  # how the student's code was confined (for instructors)
    assignment: str = manifest.DEFAULT  # whose rubric (the manifest's assignment)

    @property
    def total(self) -> float:
        return round(sum(result.score for result in self.criteria.values()), 3)

    def as_dict(self) -> dict:
        rubric = manifest.get(self.assignment)
        return {
            "total": float(self.total),
            "max_total": int(rubric.max_total),
            "criteria": {
                name: self.criteria[name].as_dict() for name in rubric.criterion_names if name in self.criteria
            },
            "isolation": self.isolation,
        }


def not_graded(name: str, reason: str, assignment: str = manifest.DEFAULT) -> CriterionResult:
    """A criterion that could not be graded at all: every point lost, with the reason."""
    points = manifest.get(assignment).criterion(name).points
    return CriterionResult(name, points, [CheckResult("not graded", 0.0, points, reason)])


def nothing_graded(reason: str, assignment: str = manifest.DEFAULT) -> Grade:
    """A grade in which no criterion could be graded (every point lost, with the reason)."""
    names = manifest.get(assignment).criterion_names
    return Grade({name: not_graded(name, reason, assignment) for name in names}, assignment=assignment)
