"""SPACE.toml: every bad field exits 2 naming it, before any trial runs."""

from __future__ import annotations

import subprocess
import sys

import pytest

from armrl.errors import ConfigError
from armrl.tune.space import check_against, override, parse_space

GOOD = {
    "objective": {"metric": "median_trials_to_first_success", "direction": "minimize"},
    "params": {
        "learner.alpha": {"low": 1e-3, "high": 4e-3, "log": True},
        "noise_hold": {"choices": [1, 2, 3]},
        "learner.hidden": {"low": 16, "high": 48, "step": 16},
    },
}


def with_param(name, spec):
    return {**GOOD, "params": {**GOOD["params"], name: spec}}


def test_a_good_space_parses_and_its_kinds_follow_the_numbers():
    space = parse_space(GOOD)
    kinds = {p.name: (p.is_int, p.choices) for p in space.params}
    assert kinds["learner.alpha"] == (False, None)
    assert kinds["learner.hidden"] == (True, None)
    assert kinds["noise_hold"][1] == (1, 2, 3)
    assert space.directions == ("minimize",) and not space.multi_objective
    assert check_against(space, "force-td", []).family == "force"


@pytest.mark.parametrize(
    ("data", "field"),
    [
        (with_param("learner.alpha", {"low": 4e-3, "high": 1e-3}), "params.learner.alpha.low"),
        (with_param("noise_hold", {"choices": []}), "params.noise_hold.choices"),
        (with_param("x", {"low": 1, "high": 2, "spread": 3}), "params.x.spread"),
        (with_param("x", {"low": -1.0, "high": 2.0, "log": True}), "params.x.low"),
        (with_param("x", {"low": 1.0}), "params.x"),
        (with_param("x", {"low": 1.0, "high": float("nan")}), "params.x.high"),
        ({**GOOD, "objective": {"metric": "m", "direction": "up"}}, "objective.direction"),
        (
            {**GOOD, "objective": {"metric": ["a", "b"], "direction": ["minimize"]}},
            "objective.direction",
        ),
        ({"params": GOOD["params"]}, "objective"),
        ({**GOOD, "params": {}}, "params"),
    ],
)
def test_bad_spaces_name_the_field(data, field):
    with pytest.raises(ConfigError) as err:
        parse_space(data)
    assert err.value.field == field


@pytest.mark.parametrize(
    ("data", "field"),
    [
        (with_param("learner.nope", {"low": 1.0, "high": 2.0}), "params.learner.nope"),
        (with_param("noise_hold", {"low": 0, "high": 3}), "params.noise_hold"),  # ge=1
        (with_param("seeds", {"low": 1, "high": 3}), "params.seeds"),
        ({**GOOD, "objective": {"metric": "force_error_cut"}}, "objective.metric"),
    ],
)
def test_fields_the_config_refuses_are_named(data, field):
    with pytest.raises(ConfigError) as err:
        check_against(parse_space(data), "force-td", [])
    assert err.value.field == field


def test_override_text_round_trips_through_the_config_loader():
    from armrl.config import load_any

    config = load_any(
        "force-td",
        [
            override("learner.alpha", 0.0025),
            override("noise_hold", 3),
            override("task.stiffness", [50.0, 300.0]),
        ],
    )
    assert config.learner.alpha == 0.0025 and config.noise_hold == 3
    assert config.task.stiffness == [50.0, 300.0]


@pytest.mark.parametrize(
    ("text", "names"),
    [
        (
            '[objective]\nmetric = "median_trials_to_first_success"\n[params]\n'
            '"learner.nope" = { low = 1.0, high = 2.0 }\n',
            "params.learner.nope",
        ),
        ("[objective\n", "--space"),
    ],
)
def test_the_command_exits_2_with_one_line(tmp_path, text, names):
    space = tmp_path / "space.toml"
    space.write_text(text)
    result = subprocess.run(
        [sys.executable, "-m", "armrl.cli", "sweep", "--config", "force-td", "--space",
         str(space), "--trials", "2", "--out", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and names in lines[0], result.stderr
    assert not (tmp_path / "out" / "trials").exists()


def test_every_space_file_in_configs_checks_against_its_config():
    """configs/sweeps/*.toml: each parses and every parameter end is a value its config (named
    in its command comment) accepts."""
    import shlex
    from pathlib import Path

    from armrl.tune.space import load_space

    files = sorted((Path(__file__).resolve().parents[2] / "configs" / "sweeps").glob("*.toml"))
    assert len(files) >= 4
    for path in files:
        comment = [ln[1:].strip().rstrip("\\") for ln in path.read_text().splitlines()
                   if ln.startswith("#")]  # fmt: skip
        words = shlex.split(
            " ".join(comment[comment.index(next(c for c in comment if "armrl sweep" in c)) :])
        )
        config = words[words.index("--config") + 1]
        sets = [words[i + 1] for i, w in enumerate(words) if w == "--set"]
        assert check_against(load_space(path), config, sets).family in ("force", "tracking")


@pytest.mark.parametrize("base", ["none", "pi"])
def test_the_registry_criteria_are_what_a_force_run_writes(base):
    """A sweep may optimise exactly the numeric criteria ``_force_criteria`` writes into a force
    run's summary (the registry's ``criteria`` for the force family), for the learner alone and
    for a hybrid."""
    from types import SimpleNamespace

    from armrl import jobs
    from armrl.experiments import force

    config = SimpleNamespace(base=base)
    final = {"mean_abs_force_error_N": 0.05, "success": True}
    final["mean_abs_force_error_full_trial_N"] = 0.06
    rows = {
        s: {"final": final, "first_success_trial": 3, "relapse": {"pass_rate": 1.0}} for s in (0, 1)
    }
    written = force._force_criteria(config, rows, [10.0, 0.2, 0.1, 1.0, 0.0], {})
    # The controller alone's figures (base_*) are the same in every trial: nothing to optimise.
    fixed = {
        "seeds",
        "summary",
        "unseen_pass",
        "base_force_error_N",
        "base_force_error_full_trial_N",
    }
    numeric = set(written) - fixed
    names = jobs.resolve(jobs.family("force").criteria)(config)
    assert set(names) == numeric
