"""The reference solution, loaded in the grader's process only (never sent to a student's process).

The reference lives in ``solutions/`` as the three lab modules, generated
from the instructor notebooks. They import each other by bare name
(``from impedance_controller import ...``); here they are loaded under
private names so that they cannot collide with a student's modules.
"""

from __future__ import annotations

import functools
import os
import sys
import types
from pathlib import Path

from forcelab import manifest

SOLUTIONS_DIR = Path(os.environ.get("FORCELAB_SOLUTIONS", Path(__file__).resolve().parent.parent / "solutions"))
MODULES = manifest.LAB07.module_names


def module_sources(solutions_dir: Path = SOLUTIONS_DIR) -> dict[str, str]:
    return {name: (Path(solutions_dir) / f"{name}.py").read_text(encoding="utf-8") for name in MODULES}


@functools.lru_cache(maxsize=1)
def namespace() -> dict:
    """{name: object} of everything the reference modules define."""
    loaded: dict[str, types.ModuleType] = {}
    saved = {name: sys.modules.get(name) for name in MODULES}
    try:
        for name, source in module_sources().items():
            module = types.ModuleType(f"forcelab_reference.{name}")
            module.__file__ = str(SOLUTIONS_DIR / f"{name}.py")
            sys.modules[name] = module  # so the next module's bare-name import finds this one
            exec(compile(source, module.__file__, "exec"), module.__dict__)  # noqa: S102
            loaded[name] = module
    finally:
        for name, previous in saved.items():
            if previous is None:
                sys.modules.pop(name, None)
            else:
                sys.modules[name] = previous
    merged: dict = {}
    for module in loaded.values():
        merged.update({k: v for k, v in vars(module).items() if not k.startswith("__")})
    return merged
