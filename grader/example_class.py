"""The bundled example class of the main job: eight students, each with a realistic mistake (or none).

Their code is the instructor's solution with one of the bank's bugs
(``tests/bank/variants.py``) written into the release notebooks, as a student
would have typed it; their analysis answers are the numbers their own code
gives, as an honest student copies them (one student copied a friend's).
"""

from __future__ import annotations

import importlib.util
import sys
import tempfile
from pathlib import Path

from grader import course, examples, lifetime

STUDENTS = {
    "ada_correct": None,  # the reference, analysis included
    "ben_q_null_zeros": "q_null_zeros",
    "chen_raw_sensor": "raw_sensor_reading",
    "dana_dead_integral": "integral_never_accumulates",
    "eli_jacobian_rows": "jacobian_rows_swapped",
    "fay_ignores_path": "surface_following_ignores_path",
    "gus_clip_forgotten": "torques_not_clipped",
    "hal_blank": "blank",
}
COPIED_ANSWERS = {"dana_dead_integral"}  # reported the reference's numbers instead of her own


def _bank():
    """The bank of variants lives with the tests; load it from the repository."""
    name = "forcelab_bank_variants"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, course.REPO_ROOT / "tests" / "bank" / "variants.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


def _answers(args):
    name, patches = args
    bank = _bank()
    with tempfile.TemporaryDirectory() as scratch:
        folder = bank.materialize(bank.Variant(name, None, "", tuple(patches)), Path(scratch))
        return name, examples.measure_answers(folder)


def build(destination: Path, log=print, jobs: int = 2) -> Path:
    bank = _bank()
    plans, to_measure = {}, []
    for student, variant_name in STUDENTS.items():
        if variant_name == "blank":
            plans[student] = {"blank": True}
            continue
        patches = bank.VARIANTS[variant_name].patches if variant_name else ()
        plans[student] = {"patches": patches, "answers": None}
        if variant_name and student not in COPIED_ANSWERS:
            to_measure.append((student, patches))
    log(f"measuring the analysis answers of {len(to_measure)} students with their own code")
    pool = lifetime.worker_pool(jobs)
    try:
        for student, answers in pool.map(_answers, to_measure):
            plans[student]["answers"] = answers
    except BaseException:
        lifetime.stop_pool(pool)
        raise
    pool.shutdown()
    return course.make_example_class(destination, plans, log=log)
