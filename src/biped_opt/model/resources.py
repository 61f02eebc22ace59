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


_ERD_FOLDER_SUFFIXES = ("_description", "_data")


def _erd_index(root: Path) -> dict[str, Path]:
    """Robot name -> URDF of an example-robot-data tree.

    Every ``*.urdf`` is found by its file stem (``solo12``, ``talos_reduced``); a robot folder
    ``<name>_description`` or ``<name>_data`` also gives ``<name>``: its ``<name>.urdf``, else
    its ``<name>_reduced.urdf``, else its only URDF.
    """
    files = sorted(root.rglob("*.urdf"))
    index: dict[str, Path] = {}
    for f in files:
        index.setdefault(f.stem, f)
    for folder in sorted(p for p in root.iterdir() if p.is_dir()):
        for suffix in _ERD_FOLDER_SUFFIXES:
            if not folder.name.endswith(suffix):
                continue
            name = folder.name[: -len(suffix)]
            inside = [f for f in files if folder in f.parents]
            by_stem = {f.stem: f for f in inside}
            choice = by_stem.get(name) or by_stem.get(f"{name}_reduced")
            if choice is None and len(inside) == 1:
                choice = inside[0]
            if choice is not None:
                index.setdefault(name, choice)
    return index


def example_robot_data_names() -> list[str]:
    """Names of the example-robot-data robots that have a URDF (see :func:`_erd_index`)."""
    root = example_robot_data_dir()
    return sorted(_erd_index(root)) if root is not None else []


def example_robot_data_urdf(name: str) -> Path | None:
    """URDF of example-robot-data robot ``name`` (``talos``, ``solo12``, ``bolt``, ...), or None.

    Raises RobotNotFoundError when the robot's folder exists but holds no URDF (``cassie``:
    SDF only).
    """
    root = example_robot_data_dir()
    if root is None or not name or "/" in name:
        return None
    found = _erd_index(root).get(name)
    if found is not None:
        return found
    for suffix in _ERD_FOLDER_SUFFIXES:
        folder = root / f"{name}{suffix}"
        if folder.is_dir():
            urdfs = sorted(p.stem for p in folder.rglob("*.urdf"))
            if urdfs:
                raise RobotNotFoundError(
                    f"example-robot-data folder {folder.name!r} holds several robots: "
                    f"{', '.join(urdfs)}; give one of these names"
                )
            others = sorted(p.name for p in folder.rglob("*") if p.suffix in (".sdf", ".xacro"))
            raise RobotNotFoundError(
                f"example-robot-data robot {name!r} ({folder.name}) has no URDF file "
                f"(found: {', '.join(others[:6]) or 'no robot description'}); biped_opt reads "
                "URDF only: convert the model to URDF and pass its path"
            )
    return None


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
