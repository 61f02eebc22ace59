"""The study grid: cases over gait x actuation x speed x clearance, and their continuation chains.

A :class:`Case` is one optimal control problem of the study (section 3.2 of the paper): a gait
(walking or running) of one robot with rigid or series-elastic ("soft") actuation, at a forward
speed ``speed`` [m/s] and with a minimum swing-foot clearance ``clearance`` (f_h) [m].

Cases that differ only by their speed form a *chain* (:func:`chains`), ordered by increasing
speed; the sweep engine solves a chain in order, warm-starting each case from its predecessor.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

from biped_opt.errors import ProblemDefinitionError
from biped_opt.vocabulary import Actuation, Gait

#: The gaits and actuations as their string values, in the order of the study's tables.
GAITS: tuple[str, ...] = tuple(g.value for g in Gait)
ACTUATIONS: tuple[str, ...] = tuple(a.value for a in Actuation)
DEFAULT_ROBOT = "softlegs"

#: Values are quantised to this many decimals, so that ids are exact and stable.
_DECIMALS = 6

# The paper's grid (section 3.2.1): v_w in [0.1, 0.6] m/s, v_r in [0.1, 1.0] m/s, step 0.05 m/s;
# f_h in [0, 0.03] m.
PAPER_WALK_SPEEDS = (0.1, 0.6, 0.05)
PAPER_RUN_SPEEDS = (0.1, 1.0, 0.05)
PAPER_CLEARANCES = (0.0, 0.01, 0.02, 0.03)

# The coarse --quick grid: three speeds a gait (common range, so transitions are computable),
# one clearance, both actuations: 12 cases in 4 chains of 3.
QUICK_WALK_SPEEDS = (0.2, 0.4, 0.6)
QUICK_RUN_SPEEDS = (0.2, 0.4, 0.6)
QUICK_CLEARANCES = (0.01,)


def _quantise(x: float, what: str) -> float:
    try:
        value = float(x)
    except (TypeError, ValueError):
        raise ProblemDefinitionError(f"{what} must be a number, got {x!r}") from None
    if not math.isfinite(value):
        raise ProblemDefinitionError(f"{what} must be finite, got {value!r}")
    value = round(value, _DECIMALS)
    return value + 0.0  # normalise -0.0


def format_value(x: float) -> str:
    """Exact decimal text of a quantised value: at least 3 decimals, more only when needed.

    ``0.4 -> "0.400"``, ``0.01 -> "0.010"``, ``0.4125 -> "0.4125"``.
    """
    text = f"{x:.{_DECIMALS}f}"
    whole, frac = text.split(".")
    frac = frac.rstrip("0").ljust(3, "0")
    return f"{whole}.{frac}"


_SLUG = re.compile(r"[^A-Za-z0-9_.]+")


def robot_slug(robot: str) -> str:
    """A file-name-safe form of a robot identifier (a name or a URDF path)."""
    slug = _SLUG.sub("_", robot).strip("_.")
    return slug or "robot"


@dataclass(frozen=True)
class Case:
    """One optimal control problem of the study.

    Attributes:
        gait: :class:`~biped_opt.vocabulary.Gait` (a string value is parsed).
        actuation: :class:`~biped_opt.vocabulary.Actuation`, rigid (eq. (1)-(2)) or soft
            (series-elastic, eq. (3)) (a string value is parsed).
        speed: average forward speed v [m/s], > 0; quantised to 1e-6 m/s.
        clearance: minimum swing-foot clearance f_h [m], >= 0; quantised to 1e-6 m.
        robot: robot identifier (built-in name, example-robot-data name or URDF path).
    """

    gait: Gait
    actuation: Actuation
    speed: float
    clearance: float
    robot: str = field(default=DEFAULT_ROBOT)

    def __post_init__(self) -> None:
        object.__setattr__(self, "gait", Gait.parse(self.gait, "gait"))
        object.__setattr__(self, "actuation", Actuation.parse(self.actuation, "actuation"))
        speed = _quantise(self.speed, "speed [m/s]")
        clearance = _quantise(self.clearance, "clearance [m]")
        if speed <= 0.0:
            raise ProblemDefinitionError(f"speed must be > 0 m/s, got {speed!r}")
        if clearance < 0.0:
            raise ProblemDefinitionError(f"clearance must be >= 0 m, got {clearance!r}")
        if not isinstance(self.robot, str) or not self.robot:
            raise ProblemDefinitionError(f"robot must be a non-empty string, got {self.robot!r}")
        object.__setattr__(self, "speed", speed)
        object.__setattr__(self, "clearance", clearance)

    @property
    def id(self) -> str:
        """Stable identifier, used as file name: ``walk-soft-v0.400-f0.010``.

        For a robot other than the default ``softlegs`` the robot slug is appended after ``@``:
        ``walk-soft-v0.400-f0.010@talos``.
        """
        v, f = format_value(self.speed), format_value(self.clearance)
        base = f"{self.gait}-{self.actuation}-v{v}-f{f}"
        if self.robot != DEFAULT_ROBOT:
            base += "@" + robot_slug(self.robot)
        return base

    @property
    def chain_key(self) -> tuple[str, str, str, float]:
        """Cases with the same key form one continuation chain: (robot, gait, actuation, f_h)."""
        return (self.robot, self.gait, self.actuation, self.clearance)

    def sort_key(self) -> tuple[str, int, int, float, float]:
        """Deterministic order: robot, gait, actuation, clearance, speed."""
        return (
            self.robot,
            GAITS.index(self.gait),
            ACTUATIONS.index(self.actuation),
            self.clearance,
            self.speed,
        )

    def to_dict(self) -> dict[str, object]:
        """The fields as a JSON-able mapping (inverse: :meth:`from_dict`)."""
        return {
            "gait": self.gait.value,
            "actuation": self.actuation.value,
            "speed": self.speed,
            "clearance": self.clearance,
            "robot": self.robot,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, object]) -> Case:
        """Build a case from :meth:`to_dict` output."""
        try:
            return cls(
                gait=data["gait"],  # type: ignore[arg-type]
                actuation=data["actuation"],  # type: ignore[arg-type]
                speed=data["speed"],  # type: ignore[arg-type]
                clearance=data["clearance"],  # type: ignore[arg-type]
                robot=data.get("robot", DEFAULT_ROBOT),  # type: ignore[arg-type]
            )
        except KeyError as exc:
            raise ProblemDefinitionError(
                f"case description lacks the field {exc.args[0]!r}; needed: gait, actuation, "
                "speed, clearance (robot optional)"
            ) from None


def speed_range(start: float, stop: float, step: float) -> list[float]:
    """Speeds ``start, start + step, ..., stop`` (stop included when on the grid) [m/s].

    Built as ``start + i * step`` and rounded, so no floating-point drift accumulates.
    """
    if not (step > 0.0 and math.isfinite(step)):
        raise ProblemDefinitionError(f"speed step must be finite and > 0, got {step!r}")
    if stop < start:
        raise ProblemDefinitionError(f"speed range stop {stop!r} is below its start {start!r}")
    n = int(math.floor((stop - start) / step + 1e-9))
    return [round(start + i * step, _DECIMALS) for i in range(n + 1)]


def build_grid(
    gaits: Iterable[str] = GAITS,
    actuations: Iterable[str] = ACTUATIONS,
    speeds: Sequence[float] | Mapping[str, Sequence[float]] = (),
    clearances: Iterable[float] = PAPER_CLEARANCES,
    robot: str = DEFAULT_ROBOT,
) -> list[Case]:
    """All cases of gaits x actuations x speeds x clearances, in :meth:`Case.sort_key` order.

    Args:
        gaits: subset of the :class:`~biped_opt.vocabulary.Gait` values.
        actuations: subset of the :class:`~biped_opt.vocabulary.Actuation` values.
        speeds: forward speeds [m/s], one list for every gait or a mapping gait -> list.
        clearances: swing-foot clearances f_h [m].
        robot: robot identifier stored in each case.

    Raises:
        ProblemDefinitionError: unknown gait/actuation, invalid values, an empty grid, or two
            values so close that their cases would share an id.
    """
    gaits = list(dict.fromkeys(gaits))
    actuations = list(dict.fromkeys(actuations))
    clearances = list(clearances)
    cases: dict[str, Case] = {}
    for gait in gaits:
        if isinstance(speeds, Mapping):
            if gait not in speeds:
                raise ProblemDefinitionError(
                    f"no speeds given for gait {gait!r}; speeds are given for {sorted(speeds)}"
                )
            gait_speeds = list(speeds[gait])
        else:
            gait_speeds = list(speeds)
        for actuation in actuations:
            for clearance in clearances:
                for speed in gait_speeds:
                    case = Case(gait, actuation, speed, clearance, robot)  # type: ignore[arg-type]
                    if case.id in cases:
                        raise ProblemDefinitionError(
                            f"two grid points give the same case {case.id!r} (values equal to "
                            f"1e-{_DECIMALS}); give distinct speeds and clearances"
                        )
                    cases[case.id] = case
    if not cases:
        raise ProblemDefinitionError(
            "the grid is empty; give at least one gait, actuation, speed and clearance"
        )
    return sorted(cases.values(), key=Case.sort_key)


def default_grid(
    robot: str = DEFAULT_ROBOT,
    quick: bool = False,
    gaits: Iterable[str] | None = None,
    actuations: Iterable[str] | None = None,
    speeds: Sequence[float] | None = None,
    clearances: Iterable[float] | None = None,
) -> list[Case]:
    """The paper's grid (240 cases), or the coarse ``--quick`` grid (12 cases), optionally subset.

    Paper grid (section 3.2.1): walking 0.1-0.6 m/s and running 0.1-1.0 m/s in steps of
    0.05 m/s; f_h in {0, 0.01, 0.02, 0.03} m; rigid and soft.  Quick grid: 0.2, 0.4, 0.6 m/s for
    both gaits, f_h = 0.01 m, rigid and soft.

    ``gaits``, ``actuations``, ``clearances`` replace the grid's lists; ``speeds`` keeps only
    the grid speeds equal to one of the given speeds [m/s] (each gait keeps its own range).
    """
    if quick:
        walk, run, grid_clearances = QUICK_WALK_SPEEDS, QUICK_RUN_SPEEDS, QUICK_CLEARANCES
    else:
        walk = tuple(speed_range(*PAPER_WALK_SPEEDS))
        run = tuple(speed_range(*PAPER_RUN_SPEEDS))
        grid_clearances = PAPER_CLEARANCES
    per_gait: dict[str, list[float]] = {Gait.WALK: list(walk), Gait.RUN: list(run)}
    if speeds is not None:
        wanted = {round(float(s), _DECIMALS) for s in speeds}
        per_gait = {g: [s for s in v if round(s, _DECIMALS) in wanted] for g, v in per_gait.items()}
    return build_grid(
        gaits=GAITS if gaits is None else gaits,
        actuations=ACTUATIONS if actuations is None else actuations,
        speeds=per_gait,
        clearances=grid_clearances if clearances is None else clearances,
        robot=robot,
    )


def chains(cases: Iterable[Case], linked: bool = True) -> list[tuple[Case, ...]]:
    """Group cases into continuation chains: same (robot, gait, actuation, clearance), by speed.

    Chains are returned in :meth:`Case.sort_key` order of their first case; duplicate cases are
    kept once.  ``linked=False``: every case is a chain of its own (no warm start from a
    neighbour; the cases are independent).
    """
    groups: dict[object, dict[str, Case]] = {}
    for case in cases:
        groups.setdefault(case.chain_key if linked else case.id, {})[case.id] = case
    result = [tuple(sorted(g.values(), key=Case.sort_key)) for g in groups.values()]
    result.sort(key=lambda chain: chain[0].sort_key())
    return result
