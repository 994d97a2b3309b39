"""A user's own controllers: ``type: module:Class`` imported from the experiment file's folder first, and the
source files a controller was loaded from, hashed.

Import
------
:func:`import_from` imports ``module`` with the given folders (the experiment file's, then those of the
files it extends) at the front of ``sys.path`` for the duration of the import only, so a module beside the
file is found from any working directory, and the module's own imports of its neighbours at import time find
them too; afterwards ``sys.path`` is as it was. One process holds one module per name: a module of that name
already loaded from elsewhere (another experiment's ``my_controllers.py``, or an installed module the file's
folder would shadow) is an error naming both files, never a silent mix-up.

Source hash
-----------
:func:`module_code` records what a controller's code is: for a single-file module, that file's sha256; for
a module inside a package, every file of its top-level package's folder (``__pycache__`` and ``*.pyc``
left out), at most :data:`MAX_CODE_FILES` files of :data:`MAX_CODE_BYTES` bytes in all. The digest is
taken when the module is first asked about in this process (at validation, right after the import), so
it describes the code this process runs. :func:`config_code` collects it for every ``module:Class`` type
of a resolved config (its controllers and its ablations' ``set`` blocks); ``dualarm batch`` puts
:func:`code_sha256` into the run id and ``versions.json`` records :func:`config_code`.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.machinery
import sys
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

#: Most files hashed for one package (a package of more is refused: say which module to hash, or split it).
MAX_CODE_FILES = 2000
#: Most bytes hashed for one package.
MAX_CODE_BYTES = 64 * 2**20

_CODE: dict[str, dict[str, Any]] = {}     # top-level module name -> its record (module_code), per process


def _top(module_name: str) -> str:
    return module_name.partition(".")[0]


def _found_in(top: str, folders: Sequence[Path]) -> Path | None:
    """The file (module or package ``__init__.py``) that ``import top`` would load from ``folders``, if any."""
    if not folders:
        return None
    spec = importlib.machinery.PathFinder.find_spec(top, [str(f) for f in folders])
    if spec is None or spec.origin in (None, "namespace"):
        return None
    return Path(spec.origin).resolve()


def _loaded_file(module: ModuleType) -> Path | None:
    file = getattr(module, "__file__", None)
    return Path(file).resolve() if file else None


def import_from(module_name: str, folders: Sequence[Path | str] = ()) -> ModuleType:
    """Import ``module_name`` with ``folders`` searched first (module docstring).

    Raises
    ------
    ImportError
        If a module of the same top-level name is already loaded from another file than the one the
        folders hold. Whatever importing the module raises goes on.
    """
    folders = [Path(f).resolve() for f in folders]
    top = _top(module_name)
    found = _found_in(top, folders)
    loaded = sys.modules.get(top)
    if loaded is not None and found is not None and _loaded_file(loaded) != found:
        raise ImportError(f"a module named {top!r} is already loaded from {_loaded_file(loaded) or 'Python itself'}, "
                          f"so {found} cannot be imported beside it: give one of them another name")
    if found is None or loaded is not None:
        return importlib.import_module(module_name)
    added = [str(f) for f in folders]
    sys.path[:0] = added
    try:
        importlib.invalidate_caches()
        return importlib.import_module(module_name)
    finally:
        for entry in added:
            if entry in sys.path:
                sys.path.remove(entry)


def module_folder(module_name: str) -> Path | None:
    """The folder to search for ``module_name``'s top-level module (its file's or its package's parent), or
    None if it is not loaded from a file."""
    loaded = sys.modules.get(_top(module_name))
    file = _loaded_file(loaded) if loaded is not None else None
    if file is None:
        return None
    return file.parent.parent if file.name == "__init__.py" else file.parent


def _package_files(root: Path) -> Iterator[Path]:
    for path in sorted(root.rglob("*")):
        if "__pycache__" in path.relative_to(root).parts or path.suffix == ".pyc" or not path.is_file():
            continue
        yield path


def module_code(module_name: str) -> dict[str, Any]:
    """``{"path", "sha256", "files"}`` of the (loaded) module's source: ``path`` the module file or the
    top-level package's folder, ``files`` relative name -> sha256, ``sha256`` the digest of those lines
    (module docstring). A module not loaded from a file (built in) has ``path`` None and no files.

    Raises
    ------
    ValueError
        If the package has more than :data:`MAX_CODE_FILES` files or :data:`MAX_CODE_BYTES` bytes.
    """
    top = _top(module_name)
    if top in _CODE:
        return _CODE[top]
    loaded = sys.modules.get(top) or importlib.import_module(top)
    file = _loaded_file(loaded)
    files: dict[str, str] = {}
    path: Path | None = None
    if file is not None:
        if file.name == "__init__.py":
            path, total = file.parent, 0
            for count, item in enumerate(_package_files(path), start=1):
                total += item.stat().st_size
                if count > MAX_CODE_FILES or total > MAX_CODE_BYTES:
                    raise ValueError(f"package {top!r} ({path}) has more than {MAX_CODE_FILES} files or "
                                     f"{MAX_CODE_BYTES} bytes to hash (the limit)")
                files[item.relative_to(path).as_posix()] = hashlib.sha256(item.read_bytes()).hexdigest()
        else:
            path = file
            files[file.name] = hashlib.sha256(file.read_bytes()).hexdigest()
    digest = hashlib.sha256("".join(f"{name} {sha}\n" for name, sha in files.items()).encode()).hexdigest()
    _CODE[top] = {"path": None if path is None else str(path), "sha256": digest, "files": files}
    return _CODE[top]


def code_types(tree: Any) -> Iterator[str]:
    """Every ``module:Class`` controller type in a config's JSON dump: the value of a key ``type`` (a
    controller) or ``….type`` (an ablation's or a sweep case's ``set``) that holds a colon."""
    if isinstance(tree, Mapping):
        for key, value in tree.items():
            if isinstance(value, str) and ":" in value and (key == "type" or str(key).endswith(".type")):
                yield value
            else:
                yield from code_types(value)
    elif isinstance(tree, (list, tuple)):
        for item in tree:
            yield from code_types(item)


def config_code(resolved: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Top-level module name -> :func:`module_code`, for every ``module:Class`` type of a resolved config
    (``config.model_dump(mode="json")``); empty when it names only registered controllers."""
    tops = sorted({_top(t.partition(":")[0]) for t in code_types(resolved)})
    return {top: module_code(top) for top in tops}


def code_sha256(resolved: Mapping[str, Any]) -> str | None:
    """One digest of :func:`config_code` (None without user code): part of a batch run's id."""
    code = config_code(resolved)
    if not code:
        return None
    return hashlib.sha256("".join(f"{top} {rec['sha256']}\n" for top, rec in code.items()).encode()).hexdigest()
