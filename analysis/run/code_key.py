"""Which code made a run: the package version and a hash of the estimator's own source.

A run is resumed only when both its configuration key (:func:`analysis.run.runner.config_key`) and
its code key match. The code key of an estimator class is a hash of

- the ``ratslam2`` package version, and
- the source files of the class's module and of every module it imports, transitively, that is
  not an installed library (read from the ``import`` statements of each file with :mod:`ast`;
  modules under the standard library's or the environment's ``site-packages`` folders are not
  followed, so numpy or GTSAM are named by the versions in ``run.json``, not hashed). The
  project's own packages and a user's modules beside their estimator are followed.

So editing an estimator's code (its module, its configuration's module, a shared kernel it
imports) changes its key, while editing a file it does not import (a plot, another estimator,
a scenario) does not. Imports made at run time through :func:`importlib.import_module` are not
seen. A file's hash is kept per (path, size, modification time), so computing keys for many
runs reads each file once.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
import os
import sysconfig
from importlib import metadata
from pathlib import Path

__all__ = ["code_key", "source_files"]


@functools.lru_cache(maxsize=1)
def _library_roots() -> tuple[str, ...]:
    """The folders of installed code: the standard library and ``site-packages``."""
    names = ("stdlib", "platstdlib", "purelib", "platlib")
    return tuple({os.path.realpath(sysconfig.get_paths()[n]) + os.sep for n in names})


def _version() -> str:
    try:
        return metadata.version("ratslam2")
    except metadata.PackageNotFoundError:
        return "not installed"


@functools.lru_cache(maxsize=4096)
def _origin(module: str) -> str | None:
    """The source file of ``module`` (None for a module without one, or one not found)."""
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError, AttributeError):
        return None
    if spec is None or not spec.origin or not spec.origin.endswith(".py"):
        return None
    if os.path.realpath(spec.origin).startswith(_library_roots()):
        return None
    return spec.origin


@functools.lru_cache(maxsize=4096)
def _parsed(path: str, size: int, mtime_ns: int) -> tuple[str, tuple[tuple[str, int, str], ...]]:
    """``(sha256 of the file, its imports as (module, level, name))`` for one version of a file."""
    data = Path(path).read_bytes()
    imports: list[tuple[str, int, str]] = []
    try:
        tree = ast.parse(data)
    except (SyntaxError, ValueError):
        tree = None
    for node in ast.walk(tree) if tree is not None else ():
        if isinstance(node, ast.Import):
            imports += [(alias.name, 0, "") for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            imports += [(node.module or "", node.level, alias.name) for alias in node.names]
    return hashlib.sha256(data).hexdigest(), tuple(imports)


def _file_state(path: str) -> tuple[str, tuple[tuple[str, int, str], ...]]:
    st = os.stat(path)
    return _parsed(path, st.st_size, st.st_mtime_ns)


def _resolve(importer: str, is_package: bool, module: str, level: int) -> str:
    if level == 0:
        return module
    base = importer.split(".") if is_package else importer.split(".")[:-1]
    base = base[: len(base) - (level - 1)] if level > 1 else base
    return ".".join([*base, module] if module else base)


def source_files(module: str) -> dict[str, str]:
    """Module name -> sha256 of its source, for ``module`` and what it imports (followed as
    the module docstring says)."""
    seen: dict[str, str] = {}
    skipped: set[str] = set()
    todo = [module]
    while todo:
        name = todo.pop()
        if name in seen or name in skipped:
            continue
        origin = _origin(name)
        if origin is None:
            skipped.add(name)
            continue
        digest, imports = _file_state(origin)
        seen[name] = digest
        is_package = os.path.basename(origin) == "__init__.py"
        for target, level, alias in imports:
            full = _resolve(name, is_package, target, level)
            if not full:
                continue
            todo.append(full)
            if alias and alias != "*":
                todo.append(f"{full}.{alias}")  # ``from pkg import module``
            parts = full.split(".")
            todo += [".".join(parts[:i]) for i in range(1, len(parts))]  # parents run first
    return seen


def code_key(class_path: str) -> str:
    """The code key of the estimator class ``"package.module:ClassName"``: 20 hex digits."""
    module = class_path.partition(":")[0]
    files = source_files(module)
    payload = "\n".join([f"ratslam2 {_version()}", *(f"{m} {h}" for m, h in sorted(files.items()))])
    return hashlib.sha256(payload.encode()).hexdigest()[:20]
