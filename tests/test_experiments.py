"""The experiments registry and the command line: every experiment runs (quickly) and saves its files."""

from __future__ import annotations

import json

import pytest

from sutton import experiments
from sutton.cli import main

NAMES = [e.name for e in experiments.all_experiments()]


def test_chapter_4_experiments_are_registered():
    assert {"book-4.1-gridworld", "book-4.3-gamblers-problem", "frozen-lake-dp", "taxi-dp"} <= set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_every_experiment_runs_quickly_and_saves_json_and_png(name, tmp_path):
    """--quick is the smoke test of an experiment: it must run end to end and write its outputs."""
    output = experiments.run_experiment(name, seeds=1, out=tmp_path, quick=True)
    saved = json.loads((tmp_path / name / "results.json").read_text())
    assert saved["experiment"] == name and saved["summary"] == json.loads(json.dumps(output.summary, default=str))
    assert any(path.suffix == ".png" and path.stat().st_size > 0 for path in output.files)


def test_unknown_experiment_lists_close_matches():
    with pytest.raises(KeyError, match="book-4.1-gridworld"):
        experiments.get("book-4.1-gridwrld")


def test_cli_unknown_name_exits_with_2(capsys):
    assert main(["run", "taxi-dpp"]) == 2
    assert "Did you mean: taxi-dp" in capsys.readouterr().err


def test_cli_list_and_run(capsys, tmp_path):
    assert main(["list"]) == 0
    assert "book-4.1-gridworld" in capsys.readouterr().out
    assert main(["run", "book-4.1-gridworld", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "v_3:   0.0  -2.4  -2.9  -3.0" in out and "figure_4_1.png" in out


def test_cli_exercise_writes_a_skeleton(capsys, tmp_path):
    assert main(["exercise", "dp", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "my_dp.py").exists()
    assert main(["exercise", "nope", "--out", str(tmp_path)]) == 2


def test_parallel_seeds_equal_serial_seeds(tmp_path):
    """--jobs changes where seeds run, not what they compute."""
    serial = experiments.run_experiment("taxi-dp", seeds=2, jobs=1, out=None, quick=True)
    parallel = experiments.run_experiment("taxi-dp", seeds=2, jobs=2, out=None, quick=True)
    assert serial.summary == parallel.summary
