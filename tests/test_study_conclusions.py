"""The paper's conclusions judged on synthetic study tables whose answers are known."""

from __future__ import annotations

import math

import pytest

from biped_opt.study import Table, default_grid
from biped_opt.study.conclusions import conclusions
from biped_opt.study.report import write_report


def _paper_table(
    rigid_run_from: float = 0.3,
    run_kzz_rate: float = -1.0,
    walk_speeds: tuple[float, ...] | None = None,
    with_soft_run: bool = True,
) -> Table:
    """A study built to reproduce every conclusion of the paper.

    Rigid walk 0.2 + v^2 + 4 f_h, rigid run 0.35 + 0.1 v + 4 f_h (v_wr rigid 0.4405 m/s);
    soft walk x (1 - 0.95 (v - 0.15)): saving 0.95 (v - 0.15), zero at 0.15 m/s (v_RS), 38 % at
    0.55 m/s (the soft walk at 0.6 m/s fails); soft run x 0.7 (saving 30 %; v_wr soft about
    0.395 m/s).  Rigid running converges from ``rigid_run_from`` m/s.  K_zz: soft walk
    2e4 exp(-3 v), soft run 1e3 exp(run_kzz_rate v) [N/m].
    """
    rows = []
    for case in default_grid(clearances=[0.0, 0.01]):
        v, f = case.speed, case.clearance
        soft = case.actuation == "soft"
        if case.gait == "walk":
            if walk_speeds is not None and soft and not any(abs(v - w) < 1e-9 for w in walk_speeds):
                continue
            cot = (0.2 + v**2 + 4 * f) * ((1 - 0.95 * (v - 0.15)) if soft else 1.0)
            kzz = 2e4 * math.exp(-3 * v)
        else:
            if soft and not with_soft_run:
                continue
            cot = (0.35 + 0.1 * v + 4 * f) * (0.7 if soft else 1.0)
            kzz = 1e3 * math.exp(run_kzz_rate * v)
        status = "optimal"
        if case.gait == "run" and not soft and v < rigid_run_from - 1e-9:
            status = "infeasible"
        if case.gait == "walk" and soft and abs(v - 0.6) < 1e-9:
            status = "max_iter"
        rec = case.to_dict() | {"case_id": case.id, "status": status, "cot": cot}
        if soft:
            rec["kzz_mean"] = kzz
        rows.append(rec)
    return Table.from_records(rows)


def _by_claim(table: Table) -> dict[str, object]:
    return {v.claim: v for v in conclusions(table)}


def test_a_paper_like_study_reproduces_every_conclusion():
    verdicts = conclusions(_paper_table())
    assert len(verdicts) == 12
    assert {v.verdict for v in verdicts} == {"reproduced"}, [
        (v.claim, v.ours) for v in verdicts if v.verdict != "reproduced"
    ]
    from biped_opt.study.analysis import soft_saving

    # soft running is 0.7 x rigid at every speed where rigid running converged (from 0.3 m/s)
    run = soft_saving(_paper_table(), "run")
    assert [v for v, _ in run] == pytest.approx([0.3 + 0.05 * i for i in range(15)])
    assert all(s == pytest.approx(0.3, abs=1e-12) for _, s in run)
    got = {v.claim: v.ours for v in verdicts}
    assert got["maximum walking saving"] == "38.0 % at 0.55 m/s"
    assert got["walk-to-run speed v_wr, rigid"] == "0.440 m/s"  # linear crossing of 0.4405
    assert got["rigid-to-soft speed v_RS"] == "0.150 m/s"
    assert (
        "rigid: 15 of 19 speeds; soft: 19 of 19 speeds"
        in got["rigid running solvable on a limited subset, soft on a wider set"]
    )


def test_each_conclusion_can_fail():
    # Rigid running everywhere: the feasibility conclusion does not hold.
    v = _by_claim(_paper_table(rigid_run_from=0.0))
    assert v["rigid running solvable on a limited subset, soft on a wider set"].verdict == (
        "not reproduced"
    )
    # Running K_zz rising with speed, and larger than walking's: both K_zz claims fail.
    v = _by_claim(_paper_table(run_kzz_rate=+8.0))
    assert v["stance-leg K_zz falls with speed, run"].verdict == "not reproduced"
    assert v["stance-leg K_zz falls with speed, walk"].verdict == "reproduced"
    assert v["running K_zz an order of magnitude below slow walking"].verdict == "not reproduced"


def test_soft_cheaper_from_the_lowest_speed_is_not_the_paper_v_rs():
    table = _paper_table()
    for row in table.rows:
        if row["gait"] == "walk" and row["actuation"] == "soft":
            v, f = row["speed"], row["clearance"]
            row["cot"] = 0.5 * (0.2 + v**2 + 4 * f)  # half the rigid walk's CoT at every speed
    v = _by_claim(table)
    assert v["rigid-to-soft speed v_RS"].verdict == "not reproduced"
    assert "already at the lowest common speed, 0.1 m/s" in v["rigid-to-soft speed v_RS"].ours
    # The saving is then 50 % at every speed: no growth with speed.
    assert v["soft walking cheaper than rigid, the saving growing with speed"].verdict == (
        "not reproduced"
    )


def test_a_partial_study_leaves_conclusions_open_with_the_reason():
    v = _by_claim(_paper_table(walk_speeds=(0.1, 0.15, 0.2), with_soft_run=False))
    trend = v["soft walking cheaper than rigid, the saving growing with speed"]
    assert trend.verdict == "open" and "values at 3 of the table's 11 speeds of walk" in trend.rule
    # The maximum over the speeds so far (4.75 % at 0.2 m/s) is below the paper's 38 %, and a
    # maximum over more speeds can still reach it: open, not "not reproduced".
    assert v["maximum walking saving"].verdict == "open"
    run = v["soft running cheaper than rigid over the whole speed range"]
    assert run.verdict == "open" and run.rule == "soft run not in this grid"
    assert v["walk-to-run speed v_wr, rigid"].verdict == "reproduced"
    assert v["v_wr lower when soft"].verdict == "open"


@pytest.mark.parametrize("full", [True, False])
def test_the_report_has_the_conclusions_table(tmp_path, full):
    table = _paper_table() if full else _paper_table(with_soft_run=False)
    study = {"cases": len(table), "converged": len(table.converged())}
    text = write_report(tmp_path, study, table, {}).read_text()
    assert "## The paper's conclusions" in text
    assert "| conclusion | paper | this study | verdict | rule |" in text
    if full:
        assert "12 reproduced, 0 not reproduced, 0 open" in text
    else:
        assert "| soft running cheaper than rigid over the whole speed range |" in text
        assert " open (the study lacks the cases they need)" in text
