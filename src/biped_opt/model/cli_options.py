"""Moved: :mod:`biped_opt.commands.robot_options` (robot option strings -> ``load_robot``
keywords).  This module re-exports its names for the importers not yet updated."""

from biped_opt.commands.robot_options import (
    FOOT_SYNTAX,
    PAIR_SYNTAX,
    parse_foot,
    parse_pair,
    robot_arguments,
)

__all__ = ["FOOT_SYNTAX", "PAIR_SYNTAX", "parse_foot", "parse_pair", "robot_arguments"]
