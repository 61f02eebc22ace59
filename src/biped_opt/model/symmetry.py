"""Left/right symmetry of a planar biped: the permutation Pi of the paper's eq. (6).

Pairs are derived from joint names (``left``/``right`` words, ``l``/``r`` words, single ``L``/``R``
letters before or after a capitalised stem) or given explicitly.  Joints without a side (base
joints, a waist pitch joint) map to themselves.  If the two joints of a pair rotate about
opposite world axes (one ``+y``, one ``-y``), the entry of Pi is -1: Pi is then a signed
permutation, still an involution.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from biped_opt.errors import SymmetryError

_SIDE_WORDS = {"left": "right", "right": "left"}


def _swap_case_like(word: str, like: str) -> str:
    if like.isupper():
        return word.upper()
    if like[:1].isupper():
        return word.capitalize()
    return word.lower()


def _side_matches(name: str) -> list[tuple[str, int, int, str, bool]]:
    """``(side, start, end, replacement, strong)`` for each side token found in ``name``."""
    out: list[tuple[str, int, int, str, bool]] = []
    # words left/right (also glued in camel case: leftHip, hipLeft, LeftKnee)
    pattern = r"(?<![a-zA-Z])(?:left|right)(?![a-z])|(?:Left|Right|LEFT|RIGHT)(?![a-z])"
    for m in re.finditer(pattern, name):
        word = m.group(0)
        side = word.lower()
        out.append((side, m.start(), m.end(), _swap_case_like(_SIDE_WORDS[side], word), True))
    # single letters l/r as separate tokens: l_hip, hip_r, leg.l.knee
    for m in re.finditer(r"(?:(?<=^)|(?<=[_\-.]))([lrLR])(?=$|[_\-.])", name):
        letter = m.group(1)
        side = "left" if letter.lower() == "l" else "right"
        other = "r" if side == "left" else "l"
        out.append((side, m.start(1), m.end(1), other.upper() if letter.isupper() else other, True))
    # glued capital letter prefix (LHipPitch, LLEG_HIP_P) or suffix (HipL)
    m = re.match(r"^([lLrR])(?=[A-Z0-9])", name)
    if m:
        letter = m.group(1)
        side = "left" if letter.lower() == "l" else "right"
        other = "r" if side == "left" else "l"
        out.append((side, 0, 1, other.upper() if letter.isupper() else other, False))
    m = re.search(r"(?<=[a-z0-9])([LR])$", name)
    if m:
        side = "left" if m.group(1) == "L" else "right"
        out.append((side, m.start(1), m.end(1), "R" if side == "left" else "L", False))
    return out


def side_candidates(name: str) -> list[tuple[str, str, bool]]:
    """Possible readings of ``name`` as a sided name.

    Returns ``(side, mirrored_name, strong)`` triples, best first; ``strong`` is True when the
    side is spelled as a word (``left``, ``right``, ``l``, ``r`` between separators), False for a
    single capital letter glued to the stem (``LHipPitch``, ``LLEG_HIP_P``, ``HipL``), which is
    accepted only if the mirrored name exists.
    """
    return [(s, name[:a] + rep + name[b:], strong) for s, a, b, rep, strong in _side_matches(name)]


def split_side(name: str) -> list[tuple[str, str]]:
    """``(side, stem)`` readings of ``name``; the stem is the name without its side token and
    without separators at the cut (``left_sole`` -> ``("left", "sole")``)."""
    out = []
    for side, a, b, _, _ in _side_matches(name):
        left, right = name[:a].rstrip("_-."), name[b:].lstrip("_-.")
        stem = f"{left}_{right}" if left and right else left + right
        out.append((side, stem))
    return out


def derive_pairs(joints: Sequence[str]) -> list[tuple[str, str]]:
    """Left/right pairs ``(left, right)`` of ``joints`` derived from their names.

    Raises SymmetryError if a joint is spelled with a side word but its mirror is missing.
    """
    names = set(joints)
    pairs: list[tuple[str, str]] = []
    seen: set[str] = set()
    for j in joints:
        if j in seen:
            continue
        cands = side_candidates(j)
        match = next(((s, m) for s, m, _ in cands if m in names and m != j), None)
        if match is None:
            strong = [c for c in cands if c[2]]
            if strong:
                raise SymmetryError(
                    f"joint {j!r} names a side ({strong[0][0]}) but its mirror "
                    f"{strong[0][1]!r} does not exist; give the pairs explicitly "
                    "(joint_pairs=[(a, b), ...] or --pair A:B)"
                )
            continue
        side, mirror = match
        seen.update((j, mirror))
        pairs.append((j, mirror) if side == "left" else (mirror, j))
    return pairs


@dataclass(frozen=True)
class Symmetry:
    """The left/right map of a planar biped's coordinates (Pi of eq. (6)).

    ``joint_pairs`` are ``(left, right)`` joint names; ``central_joints`` map to themselves;
    ``signs[i]`` is the sign of pair i (+1 for joints rotating about the same world axis).
    """

    joint_pairs: tuple[tuple[str, str], ...]
    central_joints: tuple[str, ...]
    signs: tuple[int, ...]
    joint_names: tuple[str, ...]  # 1-DoF joints of the model in v order (base first)
    actuated_joints: tuple[str, ...]

    def mirror(self, joint: str) -> str:
        """The joint that ``joint`` maps to under the left/right swap."""
        for a, b in self.joint_pairs:
            if joint == a:
                return b
            if joint == b:
                return a
        if joint in self.joint_names:
            return joint
        raise SymmetryError(f"unknown joint {joint!r}; joints: {', '.join(self.joint_names)}")

    def _sign(self, joint: str) -> int:
        for (a, b), s in zip(self.joint_pairs, self.signs, strict=True):
            if joint in (a, b):
                return s
        return 1

    def _matrix(self, names: Sequence[str]) -> np.ndarray:
        index = {n: i for i, n in enumerate(names)}
        P = np.zeros((len(names), len(names)))
        for i, n in enumerate(names):
            P[index[self.mirror(n)], i] = self._sign(n)
        return P

    def permutation_q(self) -> np.ndarray:
        """Pi on q (nq x nq): ``(Pi q)`` is q with left and right legs swapped; base unchanged."""
        return self._matrix(self.joint_names)

    def permutation_v(self) -> np.ndarray:
        """Pi on v (nv x nv); equal to :meth:`permutation_q` since every joint has 1 DoF."""
        return self._matrix(self.joint_names)

    def permutation_actuated(self) -> np.ndarray:
        """Pi on the actuated coordinates (na x na), order of ``Robot.actuated_joints``."""
        return self._matrix(self.actuated_joints)


def build_symmetry(
    joint_names: Sequence[str],
    base_joints: Iterable[str],
    actuated: Sequence[str],
    joint_types: dict[str, str],
    world_axes: dict[str, np.ndarray],
    pairs: Sequence[tuple[str, str]] | None,
) -> Symmetry:
    """Check a pair list (or derive one from names) and build the :class:`Symmetry`.

    ``joint_names``: every 1-DoF joint in v order, base first.  Explicit ``pairs`` must cover
    every non-base joint (a joint on the mid-plane is given as the self-pair ``(j, j)``).
    Raises SymmetryError naming the problem: unknown joint, joint in two pairs, unpaired joint,
    pair of different joint types, pair of an actuated and a passive joint, a base joint paired.
    """
    base = list(base_joints)
    internal = [j for j in joint_names if j not in base]
    if pairs is None:
        checked = derive_pairs(internal)
        paired = {j for p in checked for j in p}
        central = [j for j in internal if j not in paired]
    else:
        checked, central = _explicit_pairs(pairs, base, internal)
    return Symmetry(
        joint_pairs=tuple(checked),
        central_joints=tuple(central),
        signs=tuple(_pair_signs(checked, actuated, joint_types, world_axes)),
        joint_names=tuple(joint_names),
        actuated_joints=tuple(actuated),
    )


def _explicit_pairs(
    pairs: Sequence[tuple[str, str]], base: list[str], internal: list[str]
) -> tuple[list[tuple[str, str]], list[str]]:
    """Check a user's pair list: (left/right pairs, self-paired central joints)."""
    checked: list[tuple[str, str]] = []
    used: dict[str, tuple[str, str]] = {}
    central: list[str] = []
    for pair in pairs:
        if len(pair) != 2:
            raise SymmetryError(f"a symmetry pair must have two joint names, got {pair!r}")
        a, b = pair
        for j in (a, b):
            if j in base:
                raise SymmetryError(
                    f"base joint {j!r} cannot be paired; base joints {base} map to themselves"
                )
            if j not in internal:
                raise SymmetryError(
                    f"symmetry pair {pair!r}: unknown joint {j!r}; joints: {', '.join(internal)}"
                )
            if j in used and not (a == b and used[j] == (a, b)):
                raise SymmetryError(
                    f"joint {j!r} is in two symmetry pairs: {used[j]!r} and {(a, b)!r}"
                )
        used[a] = (a, b)
        used[b] = (a, b)
        if a == b:
            central.append(a)
        else:
            checked.append((a, b))
    missing = [j for j in internal if j not in used]
    if missing:
        raise SymmetryError(
            f"joints {missing} are in no symmetry pair; pair each with its mirror "
            "(A:B) or give a joint on the mid-plane as a self-pair (J:J)"
        )
    return checked, central


def _pair_signs(
    pairs: Sequence[tuple[str, str]],
    actuated: Sequence[str],
    joint_types: dict[str, str],
    world_axes: dict[str, np.ndarray],
) -> list[int]:
    """Sign of each pair (+1: same world axis, -1: opposite); checks types and actuation."""
    act = set(actuated)
    signs = []
    for a, b in pairs:
        if joint_types[a] != joint_types[b]:
            raise SymmetryError(
                f"symmetry pair ({a!r}, {b!r}) joins joints of different types "
                f"({joint_types[a]} and {joint_types[b]}); paired joints must be of the same type"
            )
        if (a in act) != (b in act):
            raise SymmetryError(
                f"symmetry pair ({a!r}, {b!r}) joins an actuated and a passive joint; "
                "both must be actuated or both passive"
            )
        signs.append(1 if float(np.dot(world_axes[a], world_axes[b])) >= 0.0 else -1)
    return signs
