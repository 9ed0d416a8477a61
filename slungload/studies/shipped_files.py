"""TOML files that ship inside the package (``scenarios/``, ``catalog/``), found by name."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from slungload.errors import ConfigError

__all__ = ["resolve_toml", "shipped_names"]


def shipped_names(folder: str) -> tuple[str, ...]:
    """Names of the TOML files in a package folder.

    Parameters
    ----------
    folder : str
        A folder inside the ``slungload.studies`` package (``"scenarios"``, ``"catalog"``).

    Returns
    -------
    tuple of str
        The names without ``.toml``, sorted.
    """
    root = resources.files("slungload.studies") / folder
    if not root.is_dir():
        return ()
    return tuple(sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml")))


def resolve_toml(name_or_path: str | Path, folder: str, what: str, listing: str) -> Path:
    """An existing file's path, else the shipped ``folder/<name>.toml``.

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        A file path or a shipped name.
    folder : str
        The package folder of the shipped files.
    what : str
        What the file is, for the error message (``"scenario"``).
    listing : str
        What the shipped files are called in the error message.

    Returns
    -------
    pathlib.Path
        The file; neither raises `ConfigError` ``no <what> '<name>' (<listing>: a, b, ...)``.
    """
    path = Path(name_or_path)
    if path.is_file():
        return path
    shipped = resources.files("slungload.studies") / folder / f"{name_or_path}.toml"
    if shipped.is_file():
        return Path(str(shipped))
    raise ConfigError(f"no {what} {str(name_or_path)!r} ({listing}: {', '.join(shipped_names(folder))})")
