"""How the command line reports a user's mistake: one line, no traceback.

A `continual_slam.errors.UserError` (a setting, file or folder given wrongly) is printed as
`error: <message>` on stderr and the command exits with status 2; every other exception keeps
its traceback. `HYDRA_FULL_ERROR=1` (train.py, as Hydra's own errors) or `cslam --verbose`
shows the traceback of a user error too.
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager

from continual_slam.errors import UserError

#: the exit status of a refused command (argparse's for a bad command line)
USER_ERROR_STATUS = 2

log = logging.getLogger("continual_slam")


def full_errors_wanted() -> bool:
    """Whether HYDRA_FULL_ERROR=1 asks for tracebacks."""
    return os.environ.get("HYDRA_FULL_ERROR", "") == "1"


def report_error(error: Exception, status: int = USER_ERROR_STATUS) -> int:
    """Print `error: <message>` on stderr (and keep it in the log); returns `status`, the exit
    status to end with."""
    log.debug("refused: %s", error)  # a run's log file keeps it beside the console line
    print(f"error: {error}", file=sys.stderr)
    return status


@contextmanager
def user_errors_reported(verbose: bool = False) -> Iterator[None]:
    """Turn a UserError raised inside into `error: ...` and SystemExit(2); with `verbose` (or
    HYDRA_FULL_ERROR=1) let it raise with its traceback."""
    try:
        yield
    except UserError as error:
        if verbose or full_errors_wanted():
            raise
        raise SystemExit(report_error(error)) from None
