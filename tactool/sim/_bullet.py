"""Import PyBullet without its banner: the C module prints "pybullet build time: ..." to the
process's standard error when first imported, an extra line in every command's stderr."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from types import ModuleType
from typing import Self, cast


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
    return cast(ModuleType, module)  # pybullet is a C extension without type information


class Closing:
    """An object that holds something to release: ``with obj:`` calls ``obj.close()`` at the end."""

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        raise NotImplementedError

    @contextlib.contextmanager
    def closed_on_error(self) -> Iterator[None]:
        """Close this object if the block raises (a half-built object is not left holding anything)."""
        try:
            yield
        except BaseException:
            self.close()
            raise


class OwnsClient(Closing):
    """An object that owns the PyBullet physics client ``self.client``: :meth:`close`
    disconnects it, once (the id becomes -1)."""

    client: int

    def close(self) -> None:
        if self.client >= 0:
            pybullet().disconnect(self.client)
            self.client = -1
