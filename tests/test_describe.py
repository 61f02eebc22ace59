"""``biped-opt describe`` through the CLI entry point."""

from __future__ import annotations

from pathlib import Path

from biped_opt.cli import main

POINTFOOT = Path(__file__).parent / "data" / "pointfoot_biped.urdf"


def test_describe_softlegs(capsys):
    assert main(["describe"]) == 0
    out = capsys.readouterr().out
    assert "robot 'softlegs'" in out
    assert "total mass 7.2000 kg" in out
    for text in ("left_hip", "right_foot_hinge", "left_ankle_loop", "left_hip <-> right_hip"):
        assert text in out
    assert "flat  frame left_sole, heel left_heel, toe left_toe" in out
    actuator_lines = [line for line in out.splitlines() if "0.0233" in line]
    assert len(actuator_lines) == 6 and all("0.08" in line for line in actuator_lines)


def test_describe_custom_robot_with_options(capsys):
    argv = ["describe", str(POINTFOOT), "--foot", "left=foot_a", "--foot", "right=foot_b"]
    argv += ["--pair", "hip_a:hip_b", "--pair", "knee_a:knee_b"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "left   point frame foot_a" in out
    assert "knee_a <-> knee_b" in out


def test_describe_bad_input_is_a_clean_error(capsys):
    assert main(["describe", str(POINTFOOT), "--foot", "left=nope", "--foot", "right=foot_b"]) == 2
    err = capsys.readouterr().err
    assert "biped-opt describe: error:" in err and "unknown frame 'nope'" in err
    assert main(["describe", "/no/such/file.urdf"]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_describe_help_mentions_options(capsys):
    try:
        main(["describe", "--help"])
    except SystemExit as exc:
        assert exc.code == 0
    out = capsys.readouterr().out
    assert "--foot" in out and "--pair" in out and "example-robot-data" in out
