"""Every preset, run as its results doc says, gives the figures the doc's tables state.

Slow (seconds to an hour per case on 2 cores; ``pytest -m slow tests/test_preset_numbers.py``).
Each case reads the expected cells from the doc's own table row, so the doc and the code cannot
drift apart: a changed number fails here until the doc says the new one. Cells are compared as
the doc prints them (3 decimals): the runs are deterministic on one platform (x86-64, float32),
and a learning run that diverged elsewhere differs by more than the last digit.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from armrl import cli
from armrl.report.reproduce import method_cells
from armrl.stats import fmt, mean_ci, section4_rows, section5_rows
from armrl.train.evaluate import evaluation_name

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
sys.path.insert(0, str(ROOT / "scripts"))
from learner_tables import force_table  # noqa: E402

pytestmark = pytest.mark.slow


def table_rows(lines: list[str]) -> list[dict[str, str]]:
    """A markdown table's rows (after its header and rule) as dicts keyed by the header."""
    rows = [[c.strip() for c in line.strip().strip("|").split("|")] for line in lines]
    return [dict(zip(rows[0], row, strict=True)) for row in rows[2:]]


def section_table(doc: str, heading: str) -> list[dict[str, str]]:
    """The first table under the heading that contains ``heading``: one dict per row."""
    lines = (RESULTS / doc).read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("#") and heading in line)
    table: list[str] = []
    for line in lines[start + 1 :]:
        if line.startswith("#"):
            break
        if line.startswith("|"):
            table.append(line)
        elif table:
            break
    assert table, f"{doc}: no table under {heading!r}"
    return table_rows(table)


def train(tmp_path: Path, name: str, *sets: str) -> dict:
    out = tmp_path / name
    args = ["train", "--config", name, "--out", str(out)]
    assert cli.main([*args, *(a for s in sets for a in ("--set", s))]) == 0
    return json.loads((out / "summary.json").read_text())


FORCE_CASES = {
    # preset, its --sets, the doc heading, the doc's column prefix
    "force-td": ("force-td", (), "(`force-td`)", ""),
    "force-td-at-50-300": (
        "force-td",
        ("task.stiffness=[50.0, 300.0]", "null_control=false", "unseen_stiffness=[]"),
        "(`force-td` at each)",
        "",
    ),
    "force-td-at-1000": (
        "force-td",
        ("task.stiffness=[1000.0]", "null_control=false", "unseen_stiffness=[]"),
        "(`force-td` at each)",
        "",
    ),
    "force-td-randomized": ("force-td-randomized", (), "(`force-td-randomized`)", ""),
    "force-hybrid-pi": ("force-hybrid-pi", (), "(`force-hybrid-pi`, `-pid`)", "PI: "),
    "force-hybrid-pid": ("force-hybrid-pid", (), "(`force-hybrid-pi`, `-pid`)", "PID: "),
}


def _doc_key(row: dict[str, str]) -> tuple[str, str]:
    stiffness = row["stiffness [N/m]"].replace(" (not trained there)", " (unseen)")
    return stiffness, row.get("learner", row.get("row", "learner"))


@pytest.mark.parametrize("case", FORCE_CASES)
def test_force_presets_give_their_tables(tmp_path, case):
    preset, sets, heading, prefix = FORCE_CASES[case]
    measured = table_rows(force_table(train(tmp_path, preset, *sets)).splitlines())
    got = {(r["stiffness [N/m]"], r["learner"]): r for r in measured}
    compared = 0
    for row in section_table("learners.md", heading):
        key = _doc_key(row)
        if key not in got:
            # The doc's table holds this run's rows and others' (another stiffness, unseen rows
            # of an untold run: ``50`` in the randomized table is the run's ``50 (unseen)``).
            key = (f"{key[0]} (unseen)", key[1])
            if key not in got:
                continue
        for column, cell in row.items():
            name = column.removeprefix(prefix).replace("final abs(", "final mean abs(")
            if column.startswith(("PI: ", "PID: ")) and not column.startswith(prefix):
                continue
            if name in got[key] and cell and name not in ("stiffness [N/m]", "wall clock [s]"):
                assert got[key][name] == cell, (case, key, column)
                compared += 1
    assert compared >= 3, f"{case}: the doc's table has no row of this run"


PROFILE_COLUMN = "Fd profile (`armrl evaluate RUN --set ...`)"


def test_force_td_profile_gives_its_table(tmp_path):
    """The four evaluations of ``force-td-profile``'s table (`scripts/learners.sh`)."""
    run = tmp_path / "force-td-profile"
    train(tmp_path, "force-td-profile")
    sine = 'task.desired_force={kind="sine", offset=1.0, amplitude=0.3, frequency=0.5}'
    cases = {
        "steps 0.5": [],
        "1 N + 0.3 N sine": [sine],
        "1 N constant": ["task.desired_force=1.0"],
        "the steps at 100 N/m": ["task.stiffness=100"],
    }
    rows = section_table("learners.md", "(`force-td-profile`)")
    for start, sets in cases.items():
        assert cli.main(["evaluate", str(run), *(a for s in sets for a in ("--set", s))]) == 0
        name = evaluation_name(sets)
        block = json.loads((run / "evaluations" / f"{name}.json").read_text())["groups"]["k300"]
        row = next(r for r in rows if r[PROFILE_COLUMN].startswith(start))
        errors = [s["mean_abs_force_error_N"] for s in block["seeds"].values()]
        assert row["learner: pass"] == f"{block['passed']}/{len(errors)}", start
        mean, half = mean_ci(errors)
        assert row["mean abs(F - Fd) [N]"].split(" (")[0] == fmt(mean, half), start


@pytest.mark.parametrize("experiment", [1, 2])
def test_tracking_presets_give_their_tables(tmp_path, experiment):
    name = f"tracking-exp{experiment}"
    summary = train(tmp_path, name)
    rows = {r["method"]: r for r in section_table("learners.md", f"`{name}`)")}
    column = "after learning" if experiment == 1 else "after learning (per joint)"
    compared = 0
    for key, entry in summary["methods"].items():
        label, ratio, _ = method_cells(key, entry)
        if label in rows:
            assert rows[label][column] == ratio, (name, label)
            compared += 1
    assert compared >= 8, f"{name}: the doc's table lacks the run's methods"


@pytest.mark.parametrize(
    "surface, learner", [(s, c) for s in ("circle", "line") for c in ("SRV", "null control")]
)
def test_paper_force_gives_its_table(tmp_path, surface, learner):
    out = tmp_path / "run"
    args = ["force-tracking", "--path", surface, "--seeds", "10", "--trials", "3000"]
    args += ["--null-control"] if learner == "null control" else []
    assert cli.main([*args, "--out", str(out)]) == 0
    rows = section4_rows(json.loads((out / "summary.json").read_text()))
    table = section_table("paper-section4.md", "What we measured")
    row = next(r for r in table if (r["path"], r["learner"]) == (surface, learner))
    assert row["survival, last 500 [s]"] == fmt(*rows["survival_s"])
    assert row["mean abs(F - Fd), last 500 [N]"] == fmt(*rows["mean_abs_force_error_N"])
    assert row["seeds with a 10 s trial"] == f"{rows['seeds_with_success']} / {rows['n_seeds']}"


#: paper-section5.md's rows, by the summary key each one reads.
SECTION5_ROWS = {
    "initial_rms_error_deg": "compensator before learning (its random initial weights)",
    "final_rms_error_deg": "compensator after learning",
    "null_control_rms_error_deg": "null control after the same iterations",
}


@pytest.mark.parametrize("command", ["one-link", "two-link"])
def test_paper_tracking_gives_its_table(tmp_path, command):
    out = tmp_path / "run"
    assert cli.main([command, "--seeds", "10", "--out", str(out)]) == 0
    rows = section5_rows(json.loads((out / "summary.json").read_text()))
    table = {r[""]: r for r in section_table("paper-section5.md", "What paper mode measures")}
    columns = ["exp. 1"] if command == "one-link" else ["exp. 2 joint 1", "exp. 2 joint 2"]
    for key, label in SECTION5_ROWS.items():
        mean, half = rows[key]
        cells = fmt(mean, half).split(", ")
        assert [table[label][c] for c in columns] == cells, (command, label)
