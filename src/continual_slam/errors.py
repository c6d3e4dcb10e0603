"""The errors a user can fix: a setting, a file or a folder given wrongly.

Their message names what is wrong and what is valid, so a front end can show it alone, in one
line and without a traceback; any other exception is a fault of the program and keeps its
traceback.
"""

from __future__ import annotations


class UserError(Exception):
    """Base of the errors whose message is the whole story for the person who ran the command."""


class ConfigError(UserError, ValueError):
    """A config value is missing, of the wrong type, out of range or not a known name; the
    message starts with the key (e.g. `buffer.capacity`)."""


class InputFileError(UserError, ValueError):
    """A file the user named cannot be read as what it should be; the message names the file."""


class MissingFileError(InputFileError, FileNotFoundError):
    """A file or folder the user named does not exist; the message names it."""
