"""The errors a user can fix: a setting, a file or a folder given wrongly.

Their message names what is wrong and what is valid. The command line (`python train.py`,
`cslam`) prints it in one line without a traceback (`continual_slam.cli.errors`); any other
exception is a fault of the program and keeps its traceback.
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


def torch_load_reason(error: Exception) -> str:
    """The line of a torch.load failure that says what is wrong with the file (torch wraps the
    unpickler's reason in a paragraph about the weights_only default)."""
    text = str(error)
    marker = "WeightsUnpickler error:"
    if marker in text:
        text = text.split(marker, 1)[1]
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    return lines[0] if lines else type(error).__name__
