"""The reference rows of the mimic_mop benchmark: the IK oracle of the reference succeeds where holding
the home posture does not, on a benchmark seed (the env's own success rule)."""

from __future__ import annotations

from mimic.envs.mop import MopEnv
from mimic.policies.mop_tracking.benchmark import episode, main


def test_the_oracle_tracks_the_reference_and_holding_home_does_not(capsys):
    env = MopEnv(cameras=())
    try:
        oracle, hold = episode(env, 200_000, "oracle"), episode(env, 200_000, "hold")
    finally:
        env.close()
    assert oracle["steps"] == hold["steps"] == len(env.reference_uv_m) - 1  # to the end of the reference
    assert oracle["success"] and oracle["distance_m"] <= 0.10
    assert not hold["success"] and hold["distance_m"] > 2 * oracle["distance_m"]
    assert main(["--seed", "200001", "--episodes", "1", "--row", "hold"]) == 0
    assert "hold mop: 0/1 successes on seeds 200001..200001" in capsys.readouterr().out
