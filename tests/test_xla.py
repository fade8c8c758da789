"""armrl.xla: the XLA option that compiles each loop as one function."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import jax
import jax.numpy as jnp
import pytest

from armrl import xla
from armrl.learn import srv
from armrl.runs import environment
from armrl.tasks import force_tracking as ft
from armrl.train.srv_force import init_carry, make_chunk, traced_values

ENTRY = f"{xla.OPTION}={xla.THRESHOLD}"


@pytest.mark.parametrize(
    ("flags", "expected"),
    [
        ("", f"--xla_backend_extra_options={ENTRY}"),
        (
            "--xla_cpu_multi_thread_eigen=false",
            f"--xla_cpu_multi_thread_eigen=false --xla_backend_extra_options={ENTRY}",
        ),
        # XLA reads one comma-separated list: the option joins it rather than adding a second.
        (
            "--xla_backend_extra_options=xla_cpu_disable_loop_unrolling=true --xla_dump_to=/d",
            f"--xla_backend_extra_options=xla_cpu_disable_loop_unrolling=true,{ENTRY} "
            "--xla_dump_to=/d",
        ),
        (
            f"--xla_backend_extra_options={xla.OPTION}=1024",
            f"--xla_backend_extra_options={xla.OPTION}=1024",
        ),
    ],
)
def test_with_option(flags, expected):
    assert xla.with_option(flags) == expected


def test_configure_never_overrides_the_users_value():
    mine = f"--xla_backend_extra_options={xla.OPTION}=1024 {xla.DEVICES_FLAG}=1"
    env = {"XLA_FLAGS": mine}
    assert xla.configure(env)
    assert env["XLA_FLAGS"] == mine
    env = {}
    assert xla.configure(env)
    devices = f"{xla.DEVICES_FLAG}={xla.host_device_count()}"
    assert env["XLA_FLAGS"] == f"--xla_backend_extra_options={ENTRY} {devices}"


def test_one_cpu_device_per_usable_core():
    assert 1 <= xla.host_device_count() <= xla.MAX_HOST_DEVICES
    # armrl's count, or the one set before armrl was imported (never overridden).
    asked = re.search(f"{xla.DEVICES_FLAG}=(\\d+)", os.environ["XLA_FLAGS"])
    assert asked is not None
    assert len(jax.devices("cpu")) == int(asked.group(1))


def test_the_option_is_in_effect_in_this_process():
    assert xla.active()
    assert environment()["xla_loops_as_one_function"] is True


def test_the_training_chunk_compiles_to_one_function():
    """The paper-mode training loop is hoisted whole (a custom call or a callback in the loop
    body would silently bring back one kernel per operation, about 5x slower)."""
    task, config = ft.make_params("circle"), srv.SRVConfig()
    carry = jax.vmap(lambda k: init_carry(task, config, k))(jax.random.split(jax.random.key(0), 2))
    compiled = make_chunk(config, 16).lower(carry, task, traced_values(config), 5, 100).compile()
    assert "xla_cpu_small_call" in compiled.as_text()


def _run(code: str, flags: str | None = None) -> subprocess.CompletedProcess:
    env = {"PATH": "/usr/bin:/bin", "JAX_PLATFORMS": "cpu"}
    if flags is not None:
        env["XLA_FLAGS"] = flags
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    )


def test_jax_started_first_warns_and_reports_inactive():
    code = (
        "import warnings; warnings.simplefilter('always')\n"
        "import jax.numpy as jnp; (jnp.ones(3) + 1).block_until_ready()\n"
        "import armrl.xla as x; print(x.active())"
    )
    result = _run(code)
    assert result.stdout.strip() == "False"
    assert "JAX started before armrl was imported" in result.stderr


def test_opting_out_with_xlas_default():
    result = _run(
        "import armrl.xla as x; print(x.active())",
        f"--xla_backend_extra_options={xla.OPTION}=1024",
    )
    assert result.stdout.strip() == "False"


def test_the_option_keeps_results_finite_and_deterministic():
    """Same seed, same numbers with the option on (two compilations of one chunk)."""
    task, config = ft.make_params("line"), srv.SRVConfig()
    carry = jax.vmap(lambda k: init_carry(task, config, k))(jax.random.split(jax.random.key(3), 2))
    outs = [
        make_chunk(config, 200)(carry, task, traced_values(config), 10, 50)[1][1] for _ in range(2)
    ]
    assert bool(jnp.all(jnp.isfinite(outs[0])))
    assert bool(jnp.array_equal(outs[0], outs[1]))
