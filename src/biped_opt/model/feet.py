"""The two feet of a loaded robot: given as :class:`FootSpec` or found from frame names."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pinocchio as pin

from biped_opt.errors import RobotDescriptionError, UnknownNameError
from biped_opt.model.robot import Foot, FootSpec
from biped_opt.model.symmetry import split_side
from biped_opt.vocabulary import FootKind

_FOOT_SUFFIXES = ("_link", "_frame", "link", "frame")
_SIDES = ("left", "right")


def foot_role(stem: str) -> str | None:
    """``"sole"``, ``"heel"`` or ``"toe"`` when a frame name's stem (side removed) names one."""
    s = stem.lower()
    for suffix in _FOOT_SUFFIXES:
        if s.endswith(suffix) and s != suffix:
            s = s[: -len(suffix)].rstrip("_")
            break
    return s if s in ("sole", "heel", "toe") else None


def find_feet(
    model: pin.Model, specs: Sequence[FootSpec | tuple[str, str]] | None, path: Path
) -> tuple[Foot, ...]:
    """The feet, left first: from ``specs`` when given, else from the frame names
    (``<side>_sole``/``_heel``/``_toe`` -> flat foot, a ``sole`` frame alone -> point foot);
    ``()`` when no frame names a foot."""
    if specs is not None:
        return _feet_from_specs(model, specs)
    return _feet_from_names(model, path)


def _feet_from_specs(
    model: pin.Model, specs: Sequence[FootSpec | tuple[str, str]]
) -> tuple[Foot, ...]:
    frames = [f.name for f in model.frames]
    given = [s if isinstance(s, FootSpec) else FootSpec(*s) for s in specs]
    sides = [s.side for s in given]
    if sorted(sides) != list(_SIDES):
        raise RobotDescriptionError(
            f"feet must be one 'left' and one 'right' foot, got sides {sides}"
        )
    out = []
    for s in sorted(given, key=lambda f: 0 if f.side == "left" else 1):
        for role, name in (("frame", s.frame), ("heel", s.heel), ("toe", s.toe)):
            if name is not None and not model.existFrame(name):
                raise UnknownNameError("frame", name, frames).in_context(f"{s.side} foot {role}")
        if (s.heel is None) != (s.toe is None):
            raise RobotDescriptionError(
                f"{s.side} foot: give both heel and toe frames (flat foot) or neither (point foot)"
            )
        kind = FootKind.FLAT if s.heel is not None else FootKind.POINT
        out.append(Foot(s.side, kind, s.frame, s.heel, s.toe))
    return tuple(out)


def _feet_from_names(model: pin.Model, path: Path) -> tuple[Foot, ...]:
    found: dict[str, dict[str, list[str]]] = {side: {} for side in _SIDES}
    for name in (f.name for f in model.frames):
        for side, stem in split_side(name):
            role = foot_role(stem)
            if role is not None:
                found[side].setdefault(role, []).append(name)
                break
    if not found["left"] and not found["right"]:
        return ()
    out = []
    for side in _SIDES:
        roles = found[side]
        if "sole" not in roles:
            other = "right" if side == "left" else "left"
            raise RobotDescriptionError(
                f"{path}: found foot frames for the {other} side ({found[other]}) but no "
                f"'{side}_sole' frame; name both feet explicitly (feet=[FootSpec('left', FRAME), "
                "FootSpec('right', FRAME)] or --foot left=FRAME --foot right=FRAME)"
            )
        sole = roles["sole"][0]
        if "heel" in roles and "toe" in roles:
            out.append(Foot(side, FootKind.FLAT, sole, roles["heel"][0], roles["toe"][0]))
        else:
            out.append(Foot(side, FootKind.POINT, sole))
    return tuple(out)
