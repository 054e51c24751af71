"""The lab's rubric as data, and the result types every check returns."""

from __future__ import annotations

import dataclasses

# The lab text's rubric: criterion -> points. All 100 points are scored automatically.
CRITERIA = {
    "jacobian": 15.0,
    "impedance": 25.0,
    "force_control": 25.0,
    "surface_following": 20.0,
    "analysis": 15.0,
}
TITLES = {
    "jacobian": "Jacobian computation",
    "impedance": "Impedance controller",
    "force_control": "Force controller",
    "surface_following": "Surface following",
    "analysis": "Analysis",
}
MAX_TOTAL = sum(CRITERIA.values())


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

    @property
    def total(self) -> float:
        return round(sum(result.score for result in self.criteria.values()), 3)

    def as_dict(self) -> dict:
        return {
            "total": float(self.total),
            "max_total": int(MAX_TOTAL),
            "criteria": {name: self.criteria[name].as_dict() for name in CRITERIA if name in self.criteria},
            "isolation": self.isolation,
        }


def not_graded(name: str, reason: str) -> CriterionResult:
    """A criterion that could not be graded at all: every point lost, with the reason."""
    return CriterionResult(name, CRITERIA[name], [CheckResult("not graded", 0.0, CRITERIA[name], reason)])
