"""One grammar for the robot options on every command; errors with the command's usage."""

from __future__ import annotations

import argparse

import pytest

from biped_opt.cli import build_parser, main
from biped_opt.commands._options import (
    add_robot_arguments,
    robot_for_result,
    robot_name,
    robot_options,
)

ROBOT = [
    "--robot",
    "pointfoot_biped",
    "--foot",
    "left=foot_a",
    "--foot",
    "right=foot_b",
    "--pair",
    "hip_a:hip_b",
    "--pair",
    "knee_a:knee_b",
    "--motor-inertia",
    "0.01",
    "--motor-inertia",
    "hip_a=0.02",
    "--srdf",
    "x.srdf",
    "--torque-limit",
    "8",
    "--motor-damping",
    "0.1",
]
REQUIRED = {"describe": [], "solve": [], "study": ["--out", "s"], "bench": ["--out", "b.json"]}


@pytest.mark.parametrize("command", sorted(REQUIRED))
def test_robot_options_parse_the_same_on_every_command(command):
    args = build_parser().parse_args([command, *REQUIRED[command], *ROBOT])
    assert robot_name(args) == "pointfoot_biped"
    assert args.foot == ["left=foot_a", "right=foot_b"]
    assert args.pair == ["hip_a:hip_b", "knee_a:knee_b"]
    assert args.motor_inertia == ["0.01", "hip_a=0.02"]
    assert (args.srdf, args.torque_limit, args.motor_damping) == ("x.srdf", ["8"], ["0.1"])


def test_play_helper_takes_the_same_options():
    """``play`` gets the robot options from :func:`add_robot_arguments` and its robot from
    :func:`robot_for_result` (the result's recorded robot unless --robot is given)."""
    parser = argparse.ArgumentParser()
    add_robot_arguments(parser)
    args = parser.parse_args(ROBOT[:10])
    meta = {"robot_args": {"robot": "softlegs"}}
    assert robot_for_result(args, meta).name == "pointfoot_biped"
    assert robot_for_result(parser.parse_args([]), meta).name == "softlegs"


def test_describe_positional_and_option_agree(capsys):
    assert main(["describe", "pointfoot_biped", *ROBOT[2:10]]) == 0
    positional = capsys.readouterr().out
    assert main(["describe", *ROBOT[:10]]) == 0
    assert capsys.readouterr().out == positional
    assert main(["describe", "softlegs", "--robot", "pointfoot_biped"]) == 2
    assert "robot given twice" in capsys.readouterr().err


@pytest.mark.parametrize("command", sorted(REQUIRED))
def test_unknown_option_shows_the_command_usage(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main([command, *REQUIRED[command], "--no-such-option"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(f"usage: biped-opt {command} ")
    assert f"biped-opt {command}: error: unrecognized arguments: --no-such-option" in err


def test_describe_warns_of_zero_motor_inertia_and_shows_sources(capsys):
    assert main(["describe", *ROBOT[:10]]) == 0
    out, err = capsys.readouterr()
    assert "warning: 4 actuated joint(s) of 'pointfoot_biped' have zero motor inertia" in err
    assert "inertia default (none given)" in out
    assert main(["describe", *ROBOT[:10], "--motor-inertia", "0.01"]) == 0
    out, err = capsys.readouterr()
    assert err == "" and "inertia option --motor-inertia" in out


def test_soft_solve_without_motor_inertia_names_the_options(capsys, tmp_path):
    code = main(["solve", *ROBOT[:10], "--actuation", "soft", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "--motor-inertia VALUE" in err and "--srdf FILE" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("extra", [[], ["--refine", "--no-verify"]])
def test_mesh_check_needs_a_verified_refinement(capsys, tmp_path, extra):
    code = main(["solve", "--mesh-check", *extra, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "give it with --refine" in err
    assert not (tmp_path / "o").exists()


def test_bench_refuses_robot_options_it_cannot_honour(capsys, tmp_path):
    code = main(["bench", "--out", str(tmp_path / "b.json"), *ROBOT[:6]])
    assert code == 2
    assert "does not take ['--foot']" in capsys.readouterr().err


def test_robot_options_store_absolute_paths(tmp_path, monkeypatch):
    (tmp_path / "r.srdf").write_text("<robot/>")
    monkeypatch.chdir(tmp_path)
    args = build_parser().parse_args(["solve", "--robot", "softlegs", "--srdf", "r.srdf"])
    stored = robot_options(args)
    assert stored["robot"] == "softlegs" and stored["srdf"] == str(tmp_path / "r.srdf")


def test_help_names_both_costs_and_the_exit_statuses(capsys):
    with pytest.raises(SystemExit):
        main(["solve", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "Analysis of series elasticity in locomotion of a planar bipedal robot" in text
    assert "effort_cot" in text and "mechanical_cot" in text and "[N m s]" in text
    assert "3 acceptable" in text and "4 converged but not verified" in text


def test_the_refinement_order_is_an_option_of_solve_and_study(capsys, tmp_path):
    from biped_opt.commands.study import _settings
    from biped_opt.vocabulary import RefineOrder

    parser = build_parser()
    args = parser.parse_args(["study", "--out", "s", "--refine-order", "intervals"])
    assert _settings(args, robot_options(args)).refine_order is RefineOrder.INTERVALS
    args = parser.parse_args(["study", "--out", "s"])
    assert _settings(args, robot_options(args)).refine_order is RefineOrder.AUTO
    assert parser.parse_args(["solve", "--refine-order", "degree"]).refine_order == "degree"
    with pytest.raises(SystemExit) as exit_:
        main(["solve", "--refine-order", "width", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "'auto', 'degree', 'intervals'" in err
    assert not (tmp_path / "o").exists()


def test_no_chain_reaches_the_study_as_a_run_option():
    from biped_opt.commands.study import _run_options

    parser = build_parser()
    assert _run_options(parser.parse_args(["study", "--out", "s"]))["chain"] is True
    assert _run_options(parser.parse_args(["study", "--out", "s", "--no-chain"]))["chain"] is False
