"""``armrl.baselines.train_seed(stop_at_success=True)`` (benchmarks/bench_rl.py): training ends
with the first successful episode."""

from __future__ import annotations

import pytest

from armrl import baselines


@pytest.mark.parametrize("stop", [True, False])
def test_training_stops_at_the_first_success_only_when_asked(monkeypatch, stop):
    pytest.importorskip("stable_baselines3")
    monkeypatch.setattr(baselines, "success", lambda *args: True)  # every episode a success
    row = baselines.train_seed("ppo", "force-tracking", 0, 600, 5.0, {}, stop_at_success=stop)
    assert row["first_success_trial"] == 0
    first_episode = round(row["survival_s"][0] / 0.02)  # [blocks] of 20 ms
    if stop:
        assert row["env_steps"] == row["env_steps_to_first_success"] == first_episode
        assert len(row["survival_s"]) == 1
    else:
        assert row["env_steps"] >= 600 and len(row["survival_s"]) > 1
