"""What the export package and its scanners share: :class:`MeshFormatError`, the one shape
of every refusal (:func:`_refuse`), the clipped quotes of file text in messages, and
:class:`_Declared`, what a raw-file scan reports for :func:`actionkit.viz.export.load_mesh` to
check trimesh's reading against. A leaf module, so that the scanners need not import the
package's ``__init__`` for these."""

from __future__ import annotations

import dataclasses
import os


class MeshFormatError(ValueError):
    """A mesh file that cannot be read (or a mesh that could not be read back once written);
    the message names the file, what was expected and what was found."""


def _refuse(path, expected: str, got: str, where: str = "") -> MeshFormatError:
    """The one shape of every refusal: ``<file>: [<where>: ]expected <...>, got <...>``."""
    where = f"{where}: " if where else ""
    return MeshFormatError(f"{os.fspath(path)}: {where}expected {expected}, got {got}")


def _clip(text, size: int = 80) -> str:
    """``repr`` of the start of a piece of the file, for messages."""
    return repr(text[:size])


@dataclasses.dataclass
class _Declared:
    """What the raw file declares, to check what trimesh made of it (None: not known)."""

    vertices: int | None = None
    triangles: int | None = None
