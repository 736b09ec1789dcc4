"""world layer: the PyBullet scene, the robot, scenario files and generators, plan validation."""
import os as _os
import sys as _sys


def _import_pybullet_quietly() -> None:
    """pybullet's C module prints its build time on stderr at import; keep the CLI's stderr
    for messages that mean something."""
    if "pybullet" in _sys.modules:
        return
    try:
        _sys.stderr.flush()
        saved = _os.dup(2)
    except (OSError, ValueError):
        import pybullet  # noqa: F401
        return
    try:
        with open(_os.devnull, "w") as null:
            _os.dup2(null.fileno(), 2)
            import pybullet  # noqa: F401
    finally:
        _os.dup2(saved, 2)
        _os.close(saved)


_import_pybullet_quietly()
