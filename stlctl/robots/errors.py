"""The error of an invalid robot descriptor, in a module of its own so that every module of
``stlctl.robots`` (the validator, the plug-in resolution, the user-system adapter, the systems'
own checks) can raise it without importing the validator: imports stay one-way.
"""

from __future__ import annotations

from pathlib import Path

from stlctl.errors import UserError


class DescriptorError(UserError, ValueError):
    """A robot descriptor is invalid; the message names the file and the key."""

    def __init__(self, path: Path | str, key: str, message: str) -> None:
        self.path, self.key, self.detail = str(path), key, message
        super().__init__(f"{path}: {key}: {message}" if key else f"{path}: {message}")
