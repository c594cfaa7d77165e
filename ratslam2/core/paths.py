"""The one home of turning user-given names into file names and keeping paths in their folders.

Every name that becomes part of a path (a scenario's ``name``, an estimator label, a sweep's
name, a ``run_id`` read back from ``runs.csv``) goes through :func:`safe_name`, and every path
built under a folder from such a name is checked by :func:`inside`. Standard library only, so
every layer can use it.
"""

from __future__ import annotations

import hashlib
import os
import re
from pathlib import Path

__all__ = ["slug", "safe_name", "inside", "MAX_NAME"]

#: Longest file name produced (characters); longer names are cut and keep a hash of the whole.
MAX_NAME = 120

_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def slug(text: str) -> str:
    """``text`` with every run of characters other than letters, digits, ``.``, ``_`` and ``-``
    replaced by one ``-``, leading and trailing ``-`` and ``.`` dropped (``"x"`` if nothing is
    left). Readable and deterministic, but two names may share a slug: where that matters, use
    :func:`safe_name`."""
    return _UNSAFE.sub("-", str(text)).strip("-.") or "x"


def safe_name(text: str) -> str:
    """A file name made from ``text``: letters, digits, ``.``, ``_`` and ``-`` only.

    Runs of other characters (path separators, ``..``, spaces, control characters) become one
    ``-``; leading and trailing ``-`` and ``.`` are dropped, so the result is never ``.``, ``..``
    or hidden. A name that had to be changed, or that is empty or longer than :data:`MAX_NAME`,
    gets a short hash of the original, so two different names never share a file. The result is
    deterministic.
    """
    text = str(text)
    plain = re.sub(r"\.{2,}", "-", slug(text)).strip("-.") or "x"
    if plain == text and len(plain) <= MAX_NAME:
        return plain
    digest = hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()[:8]
    return f"{plain[: MAX_NAME - 9]}-{digest}"


def inside(folder: str | os.PathLike, path: str | os.PathLike, what: str = "path") -> Path:
    """Return ``path`` (relative to ``folder`` unless absolute), resolved, if it lies in ``folder``.

    Raise ``ValueError`` naming ``what`` if it resolves outside ``folder``.

    Symbolic links are resolved, so a link that points out of the folder is caught too.
    """
    root = Path(folder).resolve()
    target = Path(path)
    resolved = (target if target.is_absolute() else root / target).resolve()
    if resolved != root and root not in resolved.parents:
        raise ValueError(f"{what} {str(path)!r} is outside {root}")
    return resolved
