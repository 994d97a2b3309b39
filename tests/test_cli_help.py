"""The command line's own text: --version, help for every argument of every command, a user's top-level help,
and terminal tables that stay aligned whatever a status says."""

from __future__ import annotations

import argparse
from importlib import metadata

import pytest

from dualarm.cli import build_parser, main
from dualarm.experiment import RunResult, _summary
from dualarm.terminal_table import terminal_table


def test_version(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.strip() == f"dualarm {metadata.version('dualarm')}"


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(action.choices)


def test_every_command_and_every_argument_has_help():
    parser = build_parser()
    commands = _subparsers(parser)
    assert {"run", "batch", "validate", "show", "schema", "report", "stability", "bench", "build-fmu"} <= set(commands)
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    assert all(choice.help for choice in action._choices_actions), "every command has a line in dualarm --help"
    missing = [f"{name} {a.dest}" for name, sub in commands.items() for a in sub._actions
               if not isinstance(a, argparse._HelpAction) and not a.help]
    assert not missing, f"arguments without help: {missing}"


def test_the_top_level_help_is_written_for_a_user(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    assert "``" not in text and ":mod:" not in text and "Exit codes: 0 ok" in text
    assert "dualarm run experiments/paper_table1.yaml" in text and "--version" in text
    for name in ("run", "show", "batch"):
        with pytest.raises(SystemExit):
            main([name, "--help"])
        assert "``" not in capsys.readouterr().out


def test_terminal_tables_stay_aligned_when_a_status_is_oscillating():
    metrics = {"controllers": {
        "ftsmc": {"status": "ok", "rmse": {"x": 2.1e-5, "y": 1.6e-5, "theta": 2.0e-6}, "error": None},
        "nn_ftsmc_robust_long_name": {"status": "oscillating", "rmse": {"x": 1.0e-3, "y": None, "theta": 3.0},
                                      "error": "limit cycle"}},
        "improvement_pct": {}, "improvement_pct_window": {}, "ablations": [], "baseline": None}
    lines = _summary(RunResult(out_dir="r", metrics=metrics, failed=True, errors=[])).splitlines()
    table = lines[:4]
    assert table[0].split() == ["controller", "status", "rmse_x", "rmse_y", "rmse_theta"]
    assert len({len(line) for line in table}) == 1, table
    status = table[0].index("status")
    assert all(line[status - 1] == " " and line[status] != " " for line in table[2:]), table
    for word in ("rmse_x", "rmse_theta"):      # numbers right-aligned under their heading's end
        end = table[0].index(word) + len(word)
        assert all(line[end - 1] != " " and line[end:end + 1] in (" ", "") for line in table[2:]), (word, table)
    assert table[3].split()[1] == "oscillating" and table[3].split()[3] == "-"
    assert terminal_table(["a", "b"], [["x", None]]).splitlines()[-1].split() == ["x", "-"]


def test_a_mistyped_command_or_choice_gets_the_closest(capsys):
    for argv, hint in ((["rn", "x.yaml"], '(did you mean "run"?)'), (["bench", "lop"], '(did you mean "loop"?)')):
        with pytest.raises(SystemExit) as stop:
            main(argv)
        assert stop.value.code == 2 and hint in capsys.readouterr().err
