"""Errors of the data layer: each says which file, what was expected, and how to fix it."""

from __future__ import annotations

import os

from ..errors import EqhandError

__all__ = ["DataError", "DataFileError", "IncompleteDatasetError"]


class DataError(EqhandError, ValueError):
    """A dataset on disk (or its arguments) is not what the loader expects (a user error: exit 2)."""


class DataFileError(DataError):
    """A specific file is missing, unreadable or holds the wrong content. ``path`` names it."""

    def __init__(self, path: str | os.PathLike, problem: str):
        self.path = os.fspath(path)
        super().__init__(f"{self.path} {problem}")


class IncompleteDatasetError(DataError):
    """A dataset (split) was not finished: no manifest yet. Rerun the generator to resume."""
