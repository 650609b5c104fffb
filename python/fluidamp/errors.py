"""What a user can get wrong, and the command line's exit codes (docs/cli.md).

A :class:`UserError` is a mistake in something the user gave (a file, a
key, an option, an output folder): its message is one line that names it
and says what is allowed, and the command line prints that line without a
traceback and exits with the error's code.
"""

from __future__ import annotations

#: Exit codes of ``fluidamp`` (docs/cli.md; ``fluidamp --help`` lists them).
EXIT_OK = 0
EXIT_INTERNAL = 1  # a fault in fluidamp itself: rerun with --debug for the traceback
EXIT_BAD_INPUT = 2  # a scenario, spec, option or output folder that cannot be used
EXIT_DIVERGED = 3  # the simulation diverged (partial results are saved)
EXIT_FAILED_SAMPLES = 4  # a sweep finished but some samples failed (failed.csv)
EXIT_BUSY = 5  # the output folder is being written by another fluidamp process
EXIT_NOT_MET = 6  # `fluidamp design`: no candidate meets the margin, or the probe is not stable
EXIT_INTERRUPTED = 130  # Ctrl-C (SIGINT): nothing half-written is left behind

EXIT_CODES = {
    EXIT_OK: "success",
    EXIT_INTERNAL: "internal error (a fault in fluidamp; --debug shows the traceback)",
    EXIT_BAD_INPUT: "bad input: a scenario, sweep spec, option or --out that cannot be used",
    EXIT_DIVERGED: "the simulation diverged (the partial results are saved)",
    EXIT_FAILED_SAMPLES: "sweep finished with failed samples (see failed.csv; --resume reruns them)",
    EXIT_BUSY: "--out is being written by another running fluidamp process",
    EXIT_NOT_MET: "design: no candidate meets the margin, or its simulated probe is not stable",
    EXIT_INTERRUPTED: "interrupted (Ctrl-C); no partial output is left",
}


class UserError(Exception):
    """A mistake in the user's input; the message is one line naming it."""

    exit_code = EXIT_BAD_INPUT


class InputFileError(UserError):
    """A scenario or spec file that cannot be read (missing, a folder, not UTF-8)."""


class OutputError(UserError):
    """An output folder that cannot be used (a file, not writable, not empty)."""


class OutputBusyError(UserError):
    """The output folder is held by another running fluidamp process."""

    exit_code = EXIT_BUSY


def read_text(path, what: str = "file") -> str:
    """A UTF-8 text file's content, or an :class:`InputFileError` naming it."""
    from pathlib import Path

    p = Path(path)
    try:
        return p.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise InputFileError(f"{p}: no such {what}") from None
    except IsADirectoryError:
        raise InputFileError(f"{p}: is a folder, expected a {what} (a TOML file)") from None
    except PermissionError:
        raise InputFileError(f"{p}: permission denied") from None
    except UnicodeDecodeError as e:
        raise InputFileError(f"{p}: not UTF-8 text (byte {e.start}); a {what} is a UTF-8 TOML file") from None
    except OSError as e:
        raise InputFileError(f"{p}: cannot read ({e.strerror or e})") from None


class SweepSpecError(UserError, ValueError):
    """A sweep spec is invalid; the message names the file and the key."""
