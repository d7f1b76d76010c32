"""``kinexplore identify`` on real CSV files: byte-order mark, comments, extra columns chosen by
name, standard input; the identifiability count for selection; the residual warning."""

from __future__ import annotations

import io
import json
import subprocess
import sys

import numpy as np
import pytest

from kinexplore.agents.records import UserError
from kinexplore.cli import main
from kinexplore.cli.identify import (
    RESIDUAL_WARNING_RATIO,
    check_enough_for_selection,
    read_poses,
)
from kinexplore.identification import DEFAULT_CANDIDATES, STRUCTURES, chain_model, samples_needed

from conftest import one_line_error, sample_chain

SCISSORS_X = [0.25, 0.25, 0.0, np.pi]
NOISE = 1e-3  # m and rad: the noise the samples are drawn with


@pytest.fixture
def poses(rng):
    z, _ = sample_chain("R", SCISSORS_X, 60, rng, noise=NOISE)
    return z


def plain_csv(z) -> str:
    return "x,y,phi\n" + "".join(",".join(repr(float(v)) for v in row) + "\n" for row in z)


def logged_csv(z, names=("x", "y", "phi")) -> str:
    """What a robot's logger writes: BOM, comments, a timestamp and a spare column, the pose
    columns in another order and quoted, CRLF line ends."""
    lines = ["# recorded on the bench", f'time,"{names[2]}",{names[0].upper()},flag,{names[1]}']
    for k, (x, y, phi) in enumerate(z.tolist()):
        lines.append(f"2026-12-16T10:00:{k:02d},{phi!r},{x!r},ok,{y!r}")
        if k == 10:
            lines.append("   # the operator re-grasped here")
            lines.append("")
    return "\ufeff" + "\r\n".join(lines) + "\r\n"


def test_a_logged_csv_reads_as_the_plain_one(tmp_path, poses):
    plain, logged = tmp_path / "plain.csv", tmp_path / "logged.csv"
    plain.write_text(plain_csv(poses))
    logged.write_bytes(logged_csv(poses).encode("utf-8"))
    np.testing.assert_array_equal(read_poses(str(logged)), read_poses(str(plain)))
    np.testing.assert_array_equal(read_poses(str(plain)), poses)


def test_an_all_numeric_logged_csv_reads_as_the_plain_one(tmp_path, poses):
    # numbers only (numpy's parser at once), with quotes, a spare column and another order
    lines = ["# recorded", 't,"phi",x,y']
    lines += [f'{k},"{phi!r}",{x!r},{y!r}' for k, (x, y, phi) in enumerate(poses.tolist())]
    path = tmp_path / "numeric.csv"
    path.write_text("\n".join(lines) + "\n")
    np.testing.assert_array_equal(read_poses(str(path)), poses)


def test_comments_and_blank_lines_among_numeric_rows_are_skipped(tmp_path, poses):
    lines = ["x,y,phi"] + [",".join(repr(v) for v in row) for row in poses.tolist()]
    lines[5:5] = ["# the operator re-grasped here", "", "   "]
    lines.append("")
    path = tmp_path / "numeric.csv"
    path.write_text("\n".join(lines) + "\n")
    np.testing.assert_array_equal(read_poses(str(path)), poses)


def test_columns_flag_names_the_pose_columns(tmp_path, poses, capsys):
    path = tmp_path / "named.csv"
    path.write_bytes(logged_csv(poses, names=("px", "py", "yaw")).encode("utf-8"))
    np.testing.assert_array_equal(read_poses(str(path), ("px", "py", "yaw")), poses)
    assert main(["identify", str(path), "--structure", "R", "--columns", "px,py,yaw",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["params"]["a0"] == pytest.approx(SCISSORS_X[0], abs=3e-3)
    assert main(["identify", str(path), "--structure", "R"]) == 2  # x, y, phi are not there
    line = one_line_error(capsys.readouterr())
    assert "no column x, y, phi" in line and "--columns" in line


@pytest.mark.parametrize("text", ["x,y", "x,y,y", "x,,phi", "a,b,c,d"])
def test_bad_columns_flag_is_one_line(tmp_path, poses, capsys, text):
    path = tmp_path / "data.csv"
    path.write_text(plain_csv(poses))
    assert main(["identify", str(path), "--columns", text]) == 2
    assert "--columns" in one_line_error(capsys.readouterr())


def test_dash_reads_standard_input(monkeypatch, poses, capsys):
    data = logged_csv(poses).encode("utf-8")
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(data), encoding="utf-8"))
    np.testing.assert_array_equal(read_poses("-"), poses)
    proc = subprocess.run([sys.executable, "-m", "kinexplore.cli", "identify", "-",
                           "--structure", "R", "--json"], input=data, capture_output=True)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["structure"] == "R"
    assert main(["identify", "-", "--validate", "-"]) == 2
    assert "standard input" in one_line_error(capsys.readouterr())


def test_a_bad_row_is_reported_with_its_line_in_the_file(tmp_path, poses):
    path = tmp_path / "bad.csv"
    text = logged_csv(poses).split("\r\n")
    text[5] = text[5].replace(",ok,", ",ok,oops,")  # line 6, the fourth sample, gains a cell
    path.write_text("\r\n".join(text))
    with pytest.raises(UserError, match=r"bad\.csv:6: expected 5 values, got 6"):
        read_poses(str(path))


def smallest_count(structure: str) -> int:
    """The fewest samples l with 3 l > k + p l, found by counting up."""
    model = chain_model(structure)
    l = 1
    while 3 * l <= model.n_params + model.p * l:
        l += 1
    return l


def test_samples_needed_is_the_identifiability_count():
    for structure in STRUCTURES:
        assert samples_needed(chain_model(structure)) == smallest_count(structure), structure


def test_selection_needs_enough_samples_for_every_candidate(tmp_path, poses, capsys):
    needed = max(smallest_count(s) for s in DEFAULT_CANDIDATES)
    check_enough_for_selection(needed, DEFAULT_CANDIDATES)
    with pytest.raises(UserError, match=f"RR needs {smallest_count('RR')}"):
        check_enough_for_selection(needed - 1, DEFAULT_CANDIDATES)
    # two samples of a revolute chain fit only the rigid body: selection must not answer rigid
    path = tmp_path / "two.csv"
    path.write_text(plain_csv(poses[:2]))
    assert main(["identify", str(path)]) == 2
    line = one_line_error(capsys.readouterr())
    assert "2 samples cannot choose a structure" in line and f"at least {needed}" in line
    # a forced structure needs only its own count
    path.write_text(plain_csv(poses[:smallest_count("R")]))
    assert main(["identify", str(path), "--structure", "R", "--json"]) == 0
    capsys.readouterr()


def test_a_forced_structure_far_above_the_noise_is_warned_about(tmp_path, poses, capsys):
    path = tmp_path / "data.csv"
    path.write_text(plain_csv(poses))
    assert main(["identify", str(path), "--structure", "rigid", "--noise", str(NOISE),
                 "--json"]) == 0
    captured = capsys.readouterr()
    (line,) = captured.err.strip().splitlines()
    assert "warning" in line and "times the stated noise" in line
    ratio = float(line.split("the residuals are ")[1].split(" times")[0])
    assert ratio > RESIDUAL_WARNING_RATIO
    assert json.loads(captured.out)["structure"] == ""  # the answer is still given

    for args in (["--structure", "R"], []):  # the right structure, and selection
        assert main(["identify", str(path), "--noise", str(NOISE), "--json", *args]) == 0
        assert "times the stated noise" not in capsys.readouterr().err
