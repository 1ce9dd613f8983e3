"""The one documented error type that users and the CLI see.

Every mistake a user can make (a missing file, a malformed option, a value out of range) is
raised as :class:`MsppError` or one of its subclasses, with a one-line message that says what is
wrong and what to do. The CLI prints that line and exits with status 2; anything else escaping
is a bug in mspp.
"""

from __future__ import annotations


class MsppError(Exception):
    """A user-facing error: the message is one line saying what is wrong and what to do."""


class InputError(MsppError, ValueError):
    """Input data (a file, an array, a parameter) that mspp cannot use."""


class GLError(MsppError, RuntimeError):
    """The OpenGL context could not be created or lacks a capability mspp needs."""


class ShaderError(MsppError, RuntimeError):
    """A shader failed to compose or compile (a bug in mspp, reported with the source name)."""


class MsppWarning(UserWarning):
    """Something mspp did to the data that the user should know about (downsampling, a
    lossy conversion for the GPU); the CLI prints it as one ``mspp: warning: ...`` line."""
