"""Errors the command line turns into one-line messages, in a module without heavy imports (so that
`sumo-svo` can catch them without importing torch or libsumo at start-up)."""
from __future__ import annotations

from pathlib import Path


class ConfigError(ValueError):
    """A configuration value is invalid; the message names the field and how to fix it."""


class DeviceError(ConfigError):
    """The requested torch device does not exist here."""


class ScenarioError(ValueError):
    """A scenario or its network is missing or malformed; the message says what and how to fix it."""


class CheckpointError(RuntimeError):
    """A checkpoint is missing or cannot be used."""


class CheckpointCorruptError(CheckpointError):
    def __init__(self, path: Path, reason: str):
        super().__init__(f"checkpoint {path} is corrupt: {reason}")
        self.path, self.reason = path, reason

    def __reduce__(self):  # survives pickling (errors of worker processes travel back to the parent)
        return (type(self), (self.path, self.reason))


class IncompatibleCheckpointError(CheckpointError):
    """The checkpoint was made by an incompatible format, package or architecture."""


class OutputDirLockedError(RuntimeError):
    """Another live run writes to the same output folder."""


class WriteFailedError(OSError):
    """A file could not be written (disk full, read-only, permissions): one line naming the file, the
    space the write needed and what to do; the command line prints it and exits with 2."""

    def __init__(self, path, needed_bytes: int | None, cause: BaseException):
        reason = getattr(cause, "strerror", None) or str(cause) or type(cause).__name__
        need = f" (it needed {_size(needed_bytes)})" if needed_bytes else ""
        super().__init__(f"cannot write {path}{need}: {reason}; free space on that disk or write elsewhere, then rerun")
        self.path, self.needed_bytes, self.cause = path, needed_bytes, cause

    def __reduce__(self):
        return (type(self), (self.path, self.needed_bytes, OSError(getattr(self.cause, "errno", None) or 0,
                                                                     getattr(self.cause, "strerror", None) or str(self.cause))))


def _size(n: int) -> str:
    for unit in ("bytes", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} bytes"
