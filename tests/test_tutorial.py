"""docs/tutorial.md runs as written: every marked block, with short training budgets."""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

from conftest import FORCE_SHORT

from armrl import cli

TUTORIAL = Path(__file__).resolve().parents[1] / "docs" / "tutorial.md"
#: What a test can afford instead of each preset's hours of training: the suite's shapes
#: (``conftest.FORCE_SHORT``; 2 seeds x 2 iterations, the report's), so that the evaluations,
#: animations and controllers these runs share with other tests compile once.
SHORT = {
    "force": [*FORCE_SHORT, "--set", "simulated_seconds=10"],
    "tracking": ["--seeds", "2", "--set", "iterations=2"],
}


def test_tutorial_blocks_run_as_written(tmp_path, monkeypatch, capsys):
    blocks = re.findall(r"<!-- tutorial -->\n```(sh|python)\n(.*?)```", TUTORIAL.read_text(), re.S)
    assert len(blocks) >= 6
    monkeypatch.chdir(tmp_path)
    for kind, body in blocks:
        if kind == "python":
            exec(compile(body, str(TUTORIAL), "exec"), {"__name__": "tutorial"})
            continue
        for line in filter(None, (line.strip() for line in body.splitlines())):
            args = shlex.split(line)
            assert args[0] == "armrl", line
            if args[1] == "train":
                preset = args[args.index("--config") + 1]
                args += SHORT["tracking" if preset.startswith("tracking") else "force"]
            if args[1] == "sweep":
                args[args.index("--trials") + 1] = "1"
                args += SHORT["force"]
            assert cli.main(args[1:]) == 0, line
    out = capsys.readouterr().out
    assert "mean force over" in out and "first torque" in out
    assert (tmp_path / "runs/disc/evaluations/surface-line_stiffness-200.json").is_file()
    stepped = next((tmp_path / "runs/disc/evaluations").glob("desired_force-kind-steps*.json"))
    group = json.loads(stepped.read_text())["groups"]["k300"]
    assert len(next(iter(group["seeds"].values()))["reach_s"]) == 2  # one per level
    assert (tmp_path / "runs/disc/seed0_surface-line_stiffness-200.gif").is_file()
    assert (tmp_path / "runs/fel/evaluations/case-reversed_move.json").is_file()
    assert (tmp_path / "runs/sweep/report/README.md").is_file()
    assert list((tmp_path / "runs/best/policies/k300").glob("seed*.policy"))
