"""flexspace: dynamics and control of flexible-link flexible-joint space robots.

Public API (see README): :func:`load_robot`, :func:`preset`, :class:`Robot`,
:func:`simulate`, :class:`Stepper`, :func:`load_scenario`, :func:`run_scenario`, :func:`load_result`,
:func:`export` (URDF / MJCF),
:class:`ModelError`, :class:`NumericalError`.
"""

from flexspace.version import __version__


def _numba_cache_dir():
    """Compiled-kernel cache keyed by a hash of the package source: Numba checks only a cached
    function's own file, so a change in a kernel it calls would otherwise reuse stale code."""
    import hashlib
    import os
    from pathlib import Path

    import numba

    src = Path(__file__).parent
    h = hashlib.sha1()
    for p in sorted([*src.glob("dynamics/*.py"), *src.glob("simulation/*.py"), src / "model" / "compiled.py"]):
        text = p.read_bytes()
        if b"njit" in text or p.name == "compiled.py":  # the kernels' sources only: a change elsewhere keeps the cache
            h.update(p.name.encode() + text)
    base = Path(os.environ.get("FLEXSPACE_CACHE_DIR", Path.home() / ".cache" / "flexspace"))
    path = base / f"numba-{h.hexdigest()[:12]}"
    try:
        path.mkdir(parents=True, exist_ok=True)
        numba.config.CACHE_DIR = str(path)
    except OSError:  # read-only home: Numba's default (next to the sources) still works
        pass


_numba_cache_dir()

from flexspace.dynamics import compile_notice as _compile_notice  # noqa: E402

_compile_notice.install()

# Module paths before the layered layout (0.1.0): importable for one more release, with a warning.
_MOVED = {"rotations": "dynamics", "kinematics": "dynamics", "bodies": "dynamics", "articulated": "dynamics",
          "system": "dynamics", "loads": "dynamics", "friction": "dynamics", "diagnostics": "dynamics",
          "integrate": "simulation", "feedback": "simulation", "trajectory": "simulation", "control": "simulation",
          "scenario": "io", "results": "io", "plots": "io",
          "cli": "app", "demo": "app", "sweep": "app", "crosscheck": "app"}


class _MovedModuleFinder:
    """Resolves ``flexspace.<old>`` to the module ``flexspace.<layer>.<old>`` itself (one object)."""

    @staticmethod
    def find_spec(fullname, path=None, target=None):
        pkg, _, name = fullname.rpartition(".")
        if pkg != __name__ or name not in _MOVED:
            return None
        import importlib.util

        return importlib.util.spec_from_loader(fullname, _MovedModuleFinder)

    @staticmethod
    def create_module(spec):
        import importlib
        import warnings

        new = f"{__name__}.{_MOVED[spec.name.rpartition('.')[2]]}.{spec.name.rpartition('.')[2]}"
        warnings.warn(f"{spec.name} moved to {new}; the old path goes in the next release", DeprecationWarning,
                      stacklevel=2)
        return importlib.import_module(new)

    @staticmethod
    def exec_module(module):
        pass  # already executed under its new name


def _install_moved_finder():
    import sys

    if not any(isinstance(f, _MovedModuleFinder) for f in sys.meta_path):
        sys.meta_path.append(_MovedModuleFinder())


_install_moved_finder()

from flexspace.errors import ModelError, NumericalError, OutputError
from flexspace.io.export import export
from flexspace.io.results import load_result
from flexspace.io.scenario import load_scenario, run_scenario
from flexspace.robot import Robot, load_robot, preset, robot_from_dict
from flexspace.simulation import control, trajectory
from flexspace.simulation.driver import simulate
from flexspace.simulation.integrate import SimulationResult, SineInput
from flexspace.simulation.stepper import Stepper

__all__ = ["control", "trajectory", "SimulationResult", "SineInput", "simulate", "Stepper", "ModelError", "NumericalError", "OutputError", "Robot", "load_robot",
           "preset", "robot_from_dict", "load_scenario", "run_scenario", "load_result", "export", "__version__"]


def __getattr__(name):
    """``flexspace.<old module>`` as an attribute (e.g. ``flexspace.scenario``) for one more release."""
    if name in _MOVED:
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
