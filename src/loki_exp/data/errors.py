"""The one error every reader raises on bad input.

A malformed file must be reported so that a person can open it and fix it: the message names the
file, the 1-based line (when the problem sits on one line) and what the reader expected there.
"""

from __future__ import annotations

from pathlib import Path


class DataFormatError(ValueError):
    """A data file (or folder) that does not match its format.

    ``str(err)`` reads ``"<path>:<line>: <found>; expected <expected>"`` (without ``:<line>`` when the
    problem is not tied to one line).
    """

    def __init__(self, path: str | Path, line: int | None, found: str, expected: str) -> None:
        self.path = Path(path)
        self.line = line
        self.found = found
        self.expected = expected
        where = f"{self.path}:{line}" if line is not None else f"{self.path}"
        super().__init__(f"{where}: {found}; expected {expected}")

    def __reduce__(self):  # keep the structured fields through pickling (multiprocessing workers)
        return (type(self), (self.path, self.line, self.found, self.expected))


def read_utf8(path: str | Path) -> str:
    """The text of ``path``; bytes that are not UTF-8 raise DataFormatError naming their line."""
    data = Path(path).read_bytes()
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        raise DataFormatError(path, line, f"bytes that are not UTF-8 ({err.reason} at byte {err.start})",
                              "UTF-8 text") from None
