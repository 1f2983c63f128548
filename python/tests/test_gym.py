"""The Gymnasium environment (issue 17 part 3): the checker, reproducibility against
run_scenario, the reward and bad actions."""
import os

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import tactile_grasp as tg
from tactile_grasp.gym import TactileGraspEnv
from test_module import PyGrip, SLIP


def test_the_environment_passes_the_gymnasium_checker():
    env = TactileGraspEnv(SLIP)
    check_env(env, skip_render_check=True)
    assert env.action_space.shape == (16,)
    assert env.observation_space["taxels"].shape == (4, 8, 8)
    env.close()


def test_replaying_grip_in_the_environment_gives_run_scenarios_observations_bit_for_bit():
    class Recorder(PyGrip):
        def __init__(self):
            super().__init__()
            self.seen = []

        def control(self, obs):
            self.seen.append(obs)
            return super().control(obs)

    rec = Recorder()
    r = tg.run_scenario(SLIP, controller=rec, seed=5)
    env = TactileGraspEnv(SLIP)
    obs, info = env.reset(seed=5)
    grip, k = PyGrip(), 0
    while True:
        full = info["obs"]
        for key in ["q", "targets", "f_n", "cop", "normal", "f_t", "jc", "lo", "hi", "taxels"]:
            assert np.array_equal(full[key], rec.seen[k][key], equal_nan=True), (k, key)
        obs, reward, terminated, truncated, info = env.step(grip.control(full))
        k += 1
        if terminated or truncated:
            break
    assert k == len(rec.seen) == 200 and truncated and not terminated
    o, ref = env.summary["outcome"], r.outcome
    for key in ["result", "max_slip_mm", "max_contact_slip_mm", "controller_statuses"]:
        assert o[key] == ref[key], key


def test_reset_is_deterministic_and_the_reward_follows_the_truth():
    env = TactileGraspEnv(SLIP)
    a, _ = env.reset(seed=3)
    b, _ = env.reset(seed=3)
    for key in a:
        assert np.array_equal(a[key], b[key]), key
    total, moved, steps = 0.0, 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(np.zeros(16))
        steps += 1
        total += reward
        if terminated or truncated:
            break
        assert reward <= 1.0
    # The open loop loses the cube on slip.toml: the episode terminates early with -10.
    assert terminated and env.summary["outcome"]["result"] == "lost" and reward == -10.0
    assert steps <= 200 and total < steps


def test_bad_actions_raise():
    env = TactileGraspEnv(SLIP)
    with pytest.raises(tg.RunError, match="before reset"):
        env._core.step([0.0] * 16)
    env.reset(seed=0)
    with pytest.raises(tg.RunError, match="expected 16 finite"):
        env._core.step([0.0] * 3)
    with pytest.raises(tg.RunError, match="not all finite"):
        env._core.step([float("nan")] * 16)
    env.close()
    with pytest.raises(tg.ScenarioError, match="cannot read file"):
        TactileGraspEnv("no-such.toml")


def test_the_vector_environment_steps_every_trial_as_its_own_environment_would():
    from tactile_grasp.gym import TactileGraspVecEnv

    vec = TactileGraspVecEnv(SLIP, 3)
    obs, _ = vec.reset(seed=10)
    assert obs["taxels"].shape == (3, 4, 8, 8) and obs["q"].shape == (3, 16)
    single = TactileGraspEnv(SLIP)
    ref, _ = single.reset(seed=11)
    for key in ref:
        assert np.array_equal(obs[key][1], ref[key]), key
    for _ in range(5):
        obs, rew, term, trunc, info = vec.step(np.zeros((3, 16)))
        ref, r, *_ = single.step(np.zeros(16))
    assert rew.shape == (3,) and rew[1] == r
    for key in ref:
        assert np.array_equal(obs[key][1], ref[key]), key
    vec.close()
    single.close()
