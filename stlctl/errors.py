"""The one error type the user is responsible for.

Everything a user can get wrong (a spec, a robot descriptor, a trace, a run directory, a
checkpoint, an option value) raises a subclass of :class:`UserError`. The CLI turns exactly these
into a one-line message and exit status 1; any other exception is a bug in stlctl and is shown
with its traceback. Keep this module free of imports from the rest of the package: every layer
depends on it.
"""

from __future__ import annotations


class UserError(Exception):
    """Bad input from the user: the message says what is wrong and where (file, line:col, key)."""
