import json

import numpy as np
import pytest

from kinexplore.cli import main
from kinexplore.identification import paper
from kinexplore.identification.se2 import wrap_angle


@pytest.fixture(scope="module")
def report():
    from kinexplore.cli.reproduce import build_report

    return build_report()


def test_table1_rows_1_to_5_match_the_printed_digits(report):
    for ours, theirs in zip(report["table1"][:5], paper.TABLE1[1:6], strict=True):
        assert round(ours["a0"], 2) == pytest.approx(theirs[4])
        assert round(ours["a1"], 2) == pytest.approx(theirs[5])
        assert round(ours["theta0_deg"], 2) == pytest.approx(theirs[6], abs=0.011)
        assert round(ours["theta2_deg"], 2) == pytest.approx(theirs[7], abs=0.011)


def test_table1_has_rows_1_to_10_and_converges(report):
    assert [r["n"] for r in report["table1"]] == list(range(1, 11))
    last = report["table1"][-1]
    assert last["a0"] == pytest.approx(0.25, abs=1e-6)
    assert last["a1"] == pytest.approx(0.25, abs=1e-6)
    assert abs(wrap_angle(np.radians(last["theta2_deg"] - 180))) < 1e-6


def test_table2_converges_to_truth_modulo_360(report):
    assert report["table2_converged"]
    last = report["table2"][-1]
    assert (last["a0"], last["a1"], last["a2"]) == pytest.approx((0.2, 0.3, 0.2), abs=1e-6)
    assert abs(wrap_angle(np.radians(last["theta0_deg"]))) < 1e-6
    assert abs(wrap_angle(np.radians(last["theta3_deg"] - 180.0))) < 1e-6
    assert 2 <= len(report["table2"]) <= 20


def test_printed_inconsistencies_are_pointed_out(report):
    text = " ".join(report["inconsistencies"])
    assert "row n=9" in text
    assert "174.52" in text and "-179.75" in text
    checks = paper.check_rows("RR", paper.TABLE2_TRUTH, paper.printed_poses(paper.TABLE2_DATA))
    assert [c.n for c in checks if not c.consistent] == [9]
    checks1 = paper.check_rows("R", paper.TABLE1_TRUTH, paper.printed_poses(paper.TABLE1))
    assert all(c.consistent for c in checks1)


def test_reproduce_json_schema(capsys):
    assert main(["reproduce", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["table1"][0]) == {"n", "a0", "a1", "theta0_deg", "theta2_deg"}
    assert set(out["table2"][0]) == {"n", "a0", "a1", "a2", "theta0_deg", "theta3_deg"}


def test_reproduce_text(capsys):
    assert main(["reproduce"]) == 0
    text = capsys.readouterr().out
    assert "Table I" in text and "Table II" in text and "paper" in text
