"""The job registry: every family a config can name is registered, and what it names exists."""

from __future__ import annotations

import subprocess
import sys

import pytest

from armrl import config as cfg
from armrl import jobs
from armrl.errors import ConfigError


def test_every_config_family_is_registered_with_its_model():
    families = {m.model_fields["family"].default: m for m in cfg.FAMILIES}
    assert set(jobs.FAMILIES) == set(families)
    for name, job in jobs.FAMILIES.items():
        assert job.config_model is families[name]
        assert jobs.COMMANDS[job.command] is job


@pytest.mark.parametrize("name", sorted(jobs.FAMILIES))
def test_every_reference_resolves_to_a_function(name):
    job = jobs.FAMILIES[name]
    for reference in (job.runner, job.evaluator, job.plotter):
        if reference is not None:
            assert callable(jobs.resolve(reference)), reference


def test_policy_kinds_are_kinds_armrl_policy_loads():
    from armrl import policy

    kinds = {k for job in jobs.FAMILIES.values() for k in job.policy_kinds}
    assert kinds <= set(policy.KINDS)
    assert kinds == set(policy.KINDS), "a policy kind no family writes"


def test_every_flag_names_a_config_field():
    """A flag's --set override is accepted by its family's model (a renamed field fails)."""
    values = {int: "3", float: "0.5", str: "line", None: "true"}
    for job in jobs.FAMILIES.values():
        for flag in job.flags:
            override = f"{flag.target}={values[flag.type]}"
            cfg.load(job.config_model, None, [override])


def test_family_commands_are_the_cli_commands():
    from armrl import cli

    parser = cli.build_parser()
    commands = parser._subparsers._group_actions[0].choices
    for job in jobs.FAMILIES.values():
        options = {o for a in commands[job.command]._actions for o in a.option_strings}
        assert {f.option for f in job.flags} | {"--config", "--set", "--out"} <= options
        assert commands[job.command].get_default("out").as_posix() == job.default_out


def test_importing_the_registry_imports_no_job():
    code = (
        "import sys, armrl.jobs; "
        "print(sorted(m for m in sys.modules if m.startswith(('armrl.', 'jax', 'pydantic'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert eval(out.stdout) == ["armrl.errors", "armrl.forksafety", "armrl.jobs", "armrl.xla"]


def test_unknown_family_is_one_line():
    with pytest.raises(ConfigError) as info:
        jobs.family("nope")
    assert str(info.value) == (
        "family: got 'nope'; allowed: force, force-gains, force-ppo, force-sac, paper-force, "
        "paper-one-link, paper-two-link, simulate, tracking"
    )
