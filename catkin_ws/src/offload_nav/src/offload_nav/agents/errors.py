"""The agents' errors, importable without torch (a node running a baseline policy needs them only)."""
from __future__ import annotations

import os


class PolicyFileError(Exception):
    """A policy file is missing, unreadable, corrupt, unsafe or does not fit; names file and problem."""

    def __init__(self, path: str | os.PathLike, problem: str):
        self.path, self.problem = os.fspath(path), problem
        super().__init__(f"policy file {self.path}: {problem}")
