"""The README's API example runs as printed."""

from __future__ import annotations

import re
from pathlib import Path

from conftest import FORCE_SHORT

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_example_runs(capsys):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "README.md has no python example"
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {})
    force = float(capsys.readouterr().out.strip())
    assert 0.0 <= force < 5.0


def test_readme_walkthrough_runs_as_written(tmp_path, monkeypatch, capsys):
    """The README's walkthrough, each line as printed, with a short training budget."""
    import shlex
    import subprocess
    import sys

    from armrl import cli

    text = README.read_text()
    block = re.search(r"<!-- walkthrough -->\n```sh\n(.*?)```", text, flags=re.S)
    assert block, "README.md has no walkthrough"
    root = README.parent
    monkeypatch.chdir(tmp_path)
    (tmp_path / "examples").symlink_to(root / "examples")
    lines = [line for line in block.group(1).splitlines() if line.strip()]
    assert lines[0].startswith("armrl train")
    for line in lines:
        args = shlex.split(line)
        if args[0] == "armrl":
            if args[1] == "train":  # the preset's budget is hours: a short one here
                args += [*FORCE_SHORT, "--set", "simulated_seconds=10"]
            assert cli.main(args[1:]) == 0, line
        else:
            assert args[:2] == ["python", "examples/policy_loop.py"], line
            done = subprocess.run(
                [sys.executable, *args[1:], "1.0"], capture_output=True, text=True, timeout=300
            )
            assert done.returncode == 0, done.stderr
            assert "mean |F - Fd|" in done.stdout
    run = tmp_path / "runs" / "force-hybrid"
    assert sorted(p.name for p in (run / "policies" / "k100").iterdir()) == [
        "seed0.policy",
        "seed1.policy",
    ]
    assert (run / "evaluations" / "surface-line_stiffness-200.json").is_file()
    assert (run / "seed0_surface-line_stiffness-200.gif").read_bytes()[:3] == b"GIF"
