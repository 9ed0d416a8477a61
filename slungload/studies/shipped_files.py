"""TOML files that ship inside the package (``scenarios/``, ``catalog/``), found by name."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from slungload.errors import ConfigError


def shipped_names(folder: str) -> tuple[str, ...]:
    """Names (without ``.toml``) of the files in the package folder `folder`, sorted."""
    root = resources.files("slungload.studies") / folder
    if not root.is_dir():
        return ()
    return tuple(sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml")))


def resolve_toml(name_or_path: str | Path, folder: str, what: str, listing: str) -> Path:
    """An existing file's path, else the shipped ``folder/<name>.toml``.

    Neither: `ConfigError` ``no <what> '<name>' (<listing>: a, b, ...)``.
    """
    path = Path(name_or_path)
    if path.is_file():
        return path
    shipped = resources.files("slungload.studies") / folder / f"{name_or_path}.toml"
    if shipped.is_file():
        return Path(str(shipped))
    raise ConfigError(f"no {what} {str(name_or_path)!r} ({listing}: {', '.join(shipped_names(folder))})")
