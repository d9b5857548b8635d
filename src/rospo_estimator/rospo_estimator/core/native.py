"""Which core runs: the modules mypyc compiled, or their Python source.

The compiled modules are the same source run as C, with the same float operations in the
same order, so their outputs are bitwise those of the Python (test_native checks). The
Python runs instead when ROSPO_PURE_PYTHON=1, when nothing was compiled (no mypyc at build
time), or when any source differs from the one compiled: an edit must never be shadowed by
an old build, so that case says so on stderr."""
from __future__ import annotations

import hashlib
import importlib.abc
import importlib.util
import json
import os
import sys
from pathlib import Path

# The per-sample path of the estimator, leaves first. Not here: the runners, the control law.
COMPILED_MODULES = ("planar", "friction", "params", "graph", "windowed", "moving_average", "arrival_lag", "least_squares",
                    "rotation_fit", "mass_fit", "edge", "centroid", "average_consensus", "spanning_tree",
                    "messages", "degradation", "steady", "rate_prediction", "agent")
GROUP = "rospo_core__mypyc"             # the shared library mypyc puts every module's code in
MANIFEST = GROUP + ".sources.json"     # beside it: the digest of each source it was built from
PACKAGE = __name__.rpartition(".")[0]
_HERE = Path(__file__).parent


def source_digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


class Stale(str):
    """A reason to run the Python that the user did not ask for: the build is out of date."""


def why_python() -> str | None:
    """None when the compiled modules are current and wanted; else why the Python runs (a
    Stale one when a build exists but cannot be trusted)."""
    if os.environ.get("ROSPO_PURE_PYTHON", "") not in ("", "0"):
        return "ROSPO_PURE_PYTHON is set"
    group = importlib.util.find_spec(GROUP)
    if group is None or group.origin is None:
        return "the core was built without mypyc"
    try:
        built = json.loads((Path(group.origin).parent / MANIFEST).read_text())
    except (OSError, ValueError):
        return Stale(f"the compiled core has no readable {MANIFEST}")
    for name in COMPILED_MODULES:
        if built.get(name) != source_digest((_HERE / f"{name}.py").read_bytes()):
            return Stale(f"core/{name}.py differs from the source that was compiled")
    return None


class _SourceFinder(importlib.abc.MetaPathFinder):
    """Loads the core's modules from their .py files, ahead of the compiled ones beside them."""

    def find_spec(self, fullname, path=None, target=None):
        package, _, name = fullname.rpartition(".")
        if package != PACKAGE or name not in COMPILED_MODULES:
            return None
        return importlib.util.spec_from_file_location(fullname, _HERE / f"{name}.py")


def select() -> str | None:
    """Called once, by the package, before any of its modules is imported."""
    reason = why_python()
    if reason is not None:
        sys.meta_path.insert(0, _SourceFinder())
        if isinstance(reason, Stale):
            print(f"rospo: {reason}: running the Python core (scripts/setup compiles it again)",
                  file=sys.stderr)
    return reason
