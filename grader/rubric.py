"""The lab's rubric (read from :mod:`forcelab.manifest`), and the result types every check returns."""

from __future__ import annotations

import dataclasses

from forcelab import manifest

# The lab text's rubric, from the lab manifest: criterion -> points. All 100 points are scored automatically.
CRITERIA = manifest.LAB07.points
MAX_TOTAL = manifest.LAB07.max_total
# Every criterion's title, of every assignment (criterion names are unique across assignments)
TITLES = {name: title for assignment in manifest.ASSIGNMENTS.values() for name, title in assignment.titles.items()}

# A part of a criterion graded in another notebook's autograder cell (``autograder_<part>``): its checks
# (those whose ``part`` names it) are scored there, the criterion's other checks in ``autograder_<criterion>``.
# (the manifest's ``Criterion.shares``; not to be confused with the manifest's substitutable ``Part``)
PARTS = {share.name: c.name for c in manifest.LAB07.criteria for share in c.shares}  # part -> its criterion
PART_POINTS = {share.name: share.points for c in manifest.LAB07.criteria for share in c.shares}  # [points]
PART_TITLES = {share.name: share.title for c in manifest.LAB07.criteria for share in c.shares}
CELL_PREFIX = "autograder_"
# [points] of each autograder cell, by its name without the prefix: a criterion's cell holds what its parts do not
CELL_POINTS = {
    name: points - sum(PART_POINTS[part] for part, owner in PARTS.items() if owner == name)
    for name, points in CRITERIA.items()
} | PART_POINTS


@dataclasses.dataclass
class CheckResult:
    name: str
    score: float
    max: float
    message: str
    part: str | None = None  # the part of its criterion it belongs to (see PARTS), None: the criterion's own

    def as_dict(self) -> dict:
        out = {"name": self.name, "score": float(self.score), "max": float(self.max), "message": self.message}
        if self.part:
            out["part"] = self.part
        return out


@dataclasses.dataclass
class CriterionResult:
    name: str
    max: float
    checks: list[CheckResult] = dataclasses.field(default_factory=list)
    notes: list[str] = dataclasses.field(default_factory=list)
    seconds: float = 0.0
    runs: dict = dataclasses.field(
        default_factory=dict
    )  # {label: runner.Run} its checks kept for the feedback plots (not in JSON)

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


def cells(criteria: dict[str, dict]) -> dict[str, dict]:
    """{grade_id: {"score", "max", "checks", "notes"}} of each autograder cell, from a grade's criteria dicts.

    ``autograder_<criterion>`` scores the criterion's checks that belong to no part,
    ``autograder_<part>`` those of that part. A criterion that could not be graded at all
    (one "not graded" check) gives each of its cells 0 out of the cell's points.
    """
    out = {}
    for criterion, result in criteria.items():
        checks = result["checks"]
        ungraded = len(checks) == 1 and checks[0]["name"] == "not graded"
        for part in [None] + [p for p, owner in PARTS.items() if owner == criterion]:
            mine = [check for check in checks if check.get("part") == part and not ungraded]
            maximum = CELL_POINTS.get(part or criterion, float(result["max"]))  # another assignment's: its max
            out[CELL_PREFIX + (part or criterion)] = {
                "score": round(min(maximum, sum(check["score"] for check in mine)), 3),
                "max": maximum,
                "checks": mine if not ungraded else checks,
                "notes": list(result.get("notes", [])),
            }
    return out


def not_graded(name: str, reason: str, assignment: str = manifest.DEFAULT) -> CriterionResult:
    """A criterion that could not be graded at all: every point lost, with the reason."""
    points = manifest.get(assignment).criterion(name).points
    return CriterionResult(name, points, [CheckResult("not graded", 0.0, points, reason)])


def nothing_graded(reason: str, assignment: str = manifest.DEFAULT) -> Grade:
    """A grade in which no criterion could be graded (every point lost, with the reason)."""
    names = manifest.get(assignment).criterion_names
    return Grade({name: not_graded(name, reason, assignment) for name in names}, assignment=assignment)
