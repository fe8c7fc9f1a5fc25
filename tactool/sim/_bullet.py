"""Import PyBullet without its banner: the C module prints "pybullet build time: ..." to the
process's standard error when first imported, an extra line in every command's stderr."""

from __future__ import annotations

import os
import sys
from types import ModuleType


def pybullet() -> ModuleType:
    """The pybullet module, imported with file descriptor 2 silenced the first time."""
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
            import pybullet as module
    finally:
        os.dup2(saved, 2)
        os.close(saved)
    return module
