"""Progress of a whole job by stage: a line per stage off a terminal, nothing with --quiet."""

import io
import threading
from pathlib import Path

from dualarm.cli import main
from dualarm.progress import Progress, progress_mode

PAPER = Path(__file__).resolve().parents[1] / "experiments" / "paper_table1.yaml"


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_lines_mode_says_when_each_stage_starts_and_ends():
    stream = io.StringIO()
    with Progress("job", "lines", stream) as progress:
        progress.stage("simulations", 3)
        progress.stage("plots", 2)
        threads = [threading.Thread(target=progress.advance, args=("simulations",)) for _ in range(3)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        progress.advance("plots", 2)
    lines = stream.getvalue().splitlines()
    assert lines[:2] == ["job: simulations: 3 to do", "job: plots: 2 to do"]
    assert lines[2].startswith("job: simulations: done (3, ") and lines[3].startswith("job: plots: done (2, ")
    assert lines[4].startswith("job: finished in ") and len(lines) == 5


def test_modes_follow_the_terminal_and_quiet_prints_nothing():
    assert progress_mode(False, _Terminal()) == "bar"
    assert progress_mode(False, io.StringIO()) == "lines"
    assert progress_mode(True, _Terminal()) == "quiet"
    stream = io.StringIO()
    with Progress("job", "quiet", stream) as progress:
        progress.stage("simulations", 1)
        progress.advance("simulations")
    assert stream.getvalue() == ""


def test_run_off_a_terminal_prints_its_stages_and_quiet_silences_them(tmp_path, use_fmu, capsys):
    args = ["run", str(PAPER), "--set", "timing.duration=0.02", "--set", "ablations=[]",
            "--set", "outputs.plots=[x]", "--set", "outputs.stability=false"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err
    for stage in ("simulations: 3 to do", "simulations: done", "plots: done (1,", "animation: done (1,",
                  "report: done (1,", "finished in"):
        assert f"paper_table1: {stage}" in err, err
    assert main([*args, "--out", str(tmp_path / "b"), "--quiet"]) == 0
    assert capsys.readouterr().err == ""
