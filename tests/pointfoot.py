"""The point-foot test robot of ``tests/data`` as the study spells it (robot spec strings)."""

from __future__ import annotations

from pathlib import Path

from biped_opt.study import StudySettings

POINTFOOT = Path(__file__).parent / "data" / "pointfoot_biped.urdf"


def pointfoot_study_settings(**changes) -> StudySettings:
    """StudySettings of the point-foot robot (feet foot_a / foot_b, pairs hip and knee)."""
    return StudySettings(
        robot=str(POINTFOOT),
        feet=("left=foot_a", "right=foot_b"),
        pairs=("hip_a:hip_b", "knee_a:knee_b"),
        **changes,
    )
