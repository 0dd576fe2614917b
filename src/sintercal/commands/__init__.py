"""Subcommands of the ``sintercal`` CLI, one module each (see :mod:`sintercal.cli`), and the checks
they share: help text without markup, output paths checked before anything is computed."""

from __future__ import annotations

import re
from pathlib import Path

from ..errors import InputError

_ROLE = re.compile(r":[a-z]+:`~?([^`]+)`")


def plain(doc: str) -> str:
    """The first line of a docstring as plain text for ``--help`` (no reStructuredText markup)."""
    line = doc.strip().splitlines()[0]
    return _ROLE.sub(r"\1", line).replace("``", "")


def check_output(option: str, path: str | None, suffixes: tuple[str, ...] = (), inputs=()) -> None:
    """Refuse an output path before anything is computed: its directory must exist (nothing is
    created), it must not be a directory, its suffix must be one of ``suffixes`` (if given), and it
    must not be one of the command's ``inputs`` (``(option, path)`` pairs; a None path is skipped),
    which the output would overwrite.

    Raises
    ------
    InputError
        Naming the option, the path and what is wrong.
    """
    if path is None:
        return
    out = Path(path)
    if out.is_dir():
        raise InputError(f"{option} {path}: is a directory; expected a file name")
    if suffixes and out.suffix.lower() not in suffixes:
        raise InputError(f"{option} {path}: expected a file name ending in {' or '.join(suffixes)}")
    if not out.parent.is_dir():
        raise InputError(f"{option} {path}: directory {str(out.parent)!r} does not exist; create it first")
    for name, given in inputs:
        if given is not None and Path(given).exists() and out.exists() and out.samefile(given):
            raise InputError(f"{option} {path}: is the input {name} {given}; writing would overwrite it")
