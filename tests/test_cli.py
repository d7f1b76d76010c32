import json
import subprocess
import sys

import numpy as np
import pytest

from kinexplore.cli import main

from conftest import sample_chain


def write_csv(path, z, header="x,y,phi"):
    lines = [header] + [",".join(repr(float(v)) for v in row) for row in z]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


@pytest.fixture
def scissors_csv(tmp_path, rng):
    z, _ = sample_chain("R", [0.25, 0.25, 0.0, np.pi], 300, rng, noise=1e-3)
    return write_csv(tmp_path / "data.csv", z[:200]), write_csv(tmp_path / "held.csv", z[200:])


def run_json(capsys, *args):
    code = main(["identify", *args, "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out)


def test_identify_json_schema_and_validation(capsys, scissors_csv):
    data, held = scissors_csv
    out = run_json(capsys, data, "--structure", "R", "--validate", held)
    for key in ("structure", "params", "std", "iterations", "converged", "residual_rms",
                "validation_rms"):
        assert key in out
    assert out["structure"] == "R"
    assert out["params"]["a0"] == pytest.approx(0.25, abs=0.003)
    assert abs(abs(out["params"]["theta2"]) - np.pi) < 0.01
    assert set(out["validation_rms"]) == {"position_m", "angle_rad"}
    assert out["validation_rms"]["position_m"] < 3e-3


def test_identify_auto_init_noise_method(capsys, scissors_csv):
    data, _ = scissors_csv
    assert run_json(capsys, data)["structure"] == "R"
    init = json.dumps({"a0": 1.0, "a1": 1.0, "theta0": 0.78, "theta2": 2.1})
    out = run_json(capsys, data, "--structure", "R", "--init", init, "--noise", "0.001")
    assert out["converged"]
    out = run_json(capsys, data, "--structure", "R", "--method", "I")
    assert out["params"]["a1"] == pytest.approx(0.25, abs=0.003)


def test_identify_text_output(capsys, scissors_csv):
    data, held = scissors_csv
    assert main(["identify", data, "--validate", held]) == 0
    text = capsys.readouterr().out
    assert "structure: R" in text and "deg" in text and "mm" in text and "evidence" in text


def bad_case(tmp_path, rng, kind):
    z, _ = sample_chain("R", [0.25, 0.25, 0.0, np.pi], 50, rng, noise=1e-3)
    p = tmp_path / "bad.csv"
    if kind == "missing":
        return [str(tmp_path / "nope.csv")]
    if kind == "header":
        return [write_csv(p, z, header="a,b,c")]
    if kind == "nan":
        z[3, 1] = np.nan
        return [write_csv(p, z)]
    if kind == "inf":
        z[7, 2] = np.inf
        return [write_csv(p, z)]
    if kind == "text":
        p.write_text("x,y,phi\n1,2,three\n")
        return [str(p)]
    if kind == "few":
        return [write_csv(p, z[:4]), "--structure", "RR"]
    if kind == "structure":
        return [write_csv(p, z), "--structure", "RRR"]
    if kind == "init":
        return [write_csv(p, z), "--structure", "R", "--init", '{"a0": 1}']
    if kind == "init_json":
        return [write_csv(p, z), "--structure", "R", "--init", "{nope"]
    if kind == "noise":
        return [write_csv(p, z), "--noise", "-1"]
    if kind == "diverge":
        # A fit forbidden to iterate cannot converge from a far guess.
        return [write_csv(p, z), "--structure", "R", "--init",
                '{"a0": 50, "a1": 0.0001, "theta0": 3, "theta2": 0}', "--max-iter", "1"]
    if kind == "method_I_RR":
        return [write_csv(p, z), "--structure", "RR", "--method", "I"]
    raise AssertionError(kind)


@pytest.mark.parametrize("kind", ["missing", "header", "nan", "inf", "text", "few", "structure",
                                  "init", "init_json", "noise", "diverge", "method_I_RR"])
def test_bad_input_one_line_exit_2(tmp_path, rng, kind, capsys):
    args = bad_case(tmp_path, rng, kind)
    with pytest.raises(SystemExit) as exc:
        code = main(["identify", *args])
        raise SystemExit(code)
    assert exc.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0] and "Traceback" not in captured.err


def test_console_script_runs_without_traceback(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "kinexplore.cli", "identify",
                           str(tmp_path / "missing.csv")], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stdout == "" and "no such file" in proc.stderr and "Traceback" not in proc.stderr


def test_help_for_every_command(capsys):
    for command in ("reproduce", "identify"):
        with pytest.raises(SystemExit) as exc:
            main([command, "--help"])
        assert exc.value.code == 0
        assert "--json" in capsys.readouterr().out
