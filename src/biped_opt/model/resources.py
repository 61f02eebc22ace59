"""Where robot descriptions live: built-in robots and example-robot-data."""

from __future__ import annotations

import sys
from pathlib import Path

from biped_opt.errors import RobotNotFoundError

_HERE = Path(__file__).resolve()


def builtin_robots_dir() -> Path | None:
    """The directory holding the built-in ``<name>_description`` folders.

    Installed package: ``biped_opt/robots`` (package data); source checkout: ``<repo>/robots``.
    """
    for candidate in (_HERE.parents[1] / "robots", _HERE.parents[3] / "robots"):
        if (candidate / "softlegs_description").is_dir():
            return candidate
    return None


def builtin_robot_names() -> list[str]:
    """Names of the built-in robots (``softlegs``, ...)."""
    root = builtin_robots_dir()
    if root is None:
        return []
    return sorted(
        d.name[: -len("_description")]
        for d in root.glob("*_description")
        if (d / "urdf" / f"{d.name[: -len('_description')]}.urdf").is_file()
    )


def builtin_urdf(name: str) -> Path | None:
    """Path of built-in robot ``name``'s URDF, or None."""
    root = builtin_robots_dir()
    if root is None:
        return None
    path = root / f"{name}_description" / "urdf" / f"{name}.urdf"
    return path if path.is_file() else None


def example_robot_data_dir() -> Path | None:
    """``<prefix>/share/example-robot-data/robots`` of the installed example-robot-data (cmeel)."""
    rel = Path("share") / "example-robot-data" / "robots"
    candidates: list[Path] = []
    for entry in sys.path:
        if entry:
            candidates.append(Path(entry) / "cmeel.prefix" / rel)
    try:
        import cmeel  # type: ignore[import-not-found]

        for p in getattr(cmeel, "__path__", []):
            candidates.append(Path(p).parent / "cmeel.prefix" / rel)
    except ImportError:
        pass
    candidates.append(Path(sys.prefix) / rel)
    for c in candidates:
        if c.is_dir():
            return c
    return None


def example_robot_data_names() -> list[str]:
    """Robot names ``<name>`` with ``<name>_description/urdf/<name>.urdf`` in example-robot-data."""
    root = example_robot_data_dir()
    if root is None:
        return []
    names = []
    for d in root.glob("*_description"):
        name = d.name[: -len("_description")]
        if (d / "urdf" / f"{name}.urdf").is_file():
            names.append(name)
    return sorted(names)


def example_robot_data_urdf(name: str) -> Path | None:
    """URDF of example-robot-data robot ``name``, or None."""
    root = example_robot_data_dir()
    if root is None:
        return None
    path = root / f"{name}_description" / "urdf" / f"{name}.urdf"
    return path if path.is_file() else None


def resolve_robot(source: str | Path) -> tuple[Path, str]:
    """Resolve a robot name or path to ``(urdf_path, kind)``.

    kind is "file", "builtin" or "example-robot-data".

    Order: an existing file path; a built-in name; an example-robot-data name.
    """
    text = str(source)
    path = Path(text).expanduser()
    looks_like_path = isinstance(source, Path) or text.endswith((".urdf", ".xml")) or "/" in text
    if path.is_file():
        return path.resolve(), "file"
    if looks_like_path:
        raise RobotNotFoundError(
            f"URDF file {text!r} does not exist; give an existing .urdf path, a built-in robot "
            f"({', '.join(builtin_robot_names()) or 'none found'}) or an example-robot-data name"
        )
    builtin = builtin_urdf(text)
    if builtin is not None:
        return builtin, "builtin"
    erd = example_robot_data_urdf(text)
    if erd is not None:
        return erd, "example-robot-data"
    erd_names = example_robot_data_names()
    raise RobotNotFoundError(
        f"unknown robot {text!r}: not a file, not a built-in robot "
        f"({', '.join(builtin_robot_names()) or 'none found'}), not an example-robot-data robot "
        f"({', '.join(erd_names) if erd_names else 'example-robot-data not found'})"
    )
