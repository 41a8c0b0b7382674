"""One module of an old git revision, loaded beside today's tree for side-by-side comparison.

``bench/bench_approach.py`` and ``tests/planner/test_approach_speed.py`` compare
today's approach MPC with the single-file ``planner/approach.py`` of the revision
before its speed work; both load it with :func:`load_module_at`.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import tempfile
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parent.parent
APPROACH_BASELINE_REV = "dbd7a6e"  # main before the approach speed work


def load_module_at(rev: str, path: str, name: str, root: Path = ROOT) -> ModuleType:
    """The file ``path`` as of git revision ``rev``, imported as module ``name``.

    The module imports today's packages (``planner.params`` for the approach), so it
    runs against this tree.

    Args:
        rev: Git revision.
        path: File path inside the repository, as of ``rev``.
        name: Module name to register it under in ``sys.modules`` (dataclasses look
            their module up there).
        root: The repository.

    Returns:
        The executed module.

    Raises:
        OSError: Without git.
        subprocess.CalledProcessError: When the revision or the path is not in the
            repository (a shallow clone, say).
    """
    src = subprocess.run(
        ["git", "show", f"{rev}:{path}"], cwd=root, capture_output=True, text=True, check=True
    ).stdout
    file = Path(tempfile.mkdtemp(prefix=f"{name}_")) / f"{name}.py"
    file.write_text(src)
    spec = importlib.util.spec_from_file_location(name, file)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
