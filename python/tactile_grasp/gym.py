"""A Gymnasium environment over a tactile-grasp scenario.

    from tactile_grasp.gym import TactileGraspEnv
    env = TactileGraspEnv("scenarios/slip.toml")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample() * 0)

``reset(seed=...)`` starts a trial of the scenario with that seed: the hand closes on the
object, the table goes, the main phase starts, and the first observation is the first
control tick's (one control period, 10 ms, into the main phase). The scenario's
perturbations run as scripted. Each ``step`` applies an action and runs one control
period of physics (its physics steps, sensing, estimation) to the next control tick.

Observation (a ``Dict``; what a real controller may see, never the ground truth; P pads,
n joints):
    q, targets (n, rad); taxels (P, rows, cols, Pa: the sensed pressure maps, or
    (P, taxels) when the pads differ); f_n (P, N), cop (P, 3, m, palm frame), normal (P, 3),
    f_t (P, 3, N), gamma (P, N: the estimated friction margin), h (P: the slip indicator),
    in_contact (P), slip (P: the slip flag).
``info["obs"]`` holds the full controller observation of ``tactile_grasp.run_scenario``'s
Python controllers (contact Jacobians ``jc``, the tick's Δq bounds ``lo``/``hi``, the plan,
the settings), ``info["truth"]`` the tick's ground truth for scoring.

Action: Δq, the change of the joint targets (n, rad), bounded by the scenario's trust
region (default 0.02 rad); the targets stay within the joint limits.

Reward, per control tick, from the ground truth (the environment scores; the agent never
sees it): +1 while every planned pad touches the object with a positive true friction
margin (``min_true_margin > 0``), minus 1 per millimetre the object moved in the palm
frame during the tick. The episode ends when the trial does: at the scenario's duration, or
earlier when the object has moved ``stop_distance`` (50 mm by default). It is
``terminated`` (with a further -10) when the trial's outcome is not held: the object moved
more than ``held_within`` (10 mm) or fell; else ``truncated``.
"""
import json
import os

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _tactile_grasp as _native

_KEYS = ["q", "targets", "taxels", "f_n", "cop", "normal", "f_t", "gamma", "h", "in_contact", "slip"]


class TactileGraspEnv(gym.Env):
    """One scenario as an episodic environment (see the module's documentation)."""

    metadata = {"render_modes": []}

    def __init__(self, scenario):
        self._core = _native.EnvCore(os.fspath(scenario))
        (n, pads, taxels, grids, lower, upper, trust, duration, period) = self._core.layout()
        self.n_joints, self.n_pads, self.duration, self.period = n, pads, duration, period
        self._grid = grids[0] if len(set(grids)) == 1 else None
        tshape = (pads,) + (tuple(self._grid) if self._grid else (taxels,))
        inf = np.inf
        box = lambda shape, lo=-inf, hi=inf, dt=np.float64: spaces.Box(lo, hi, shape, dt)
        self.observation_space = spaces.Dict(
            {
                "q": box((n,)),
                "targets": box((n,)),
                "taxels": box(tshape, dt=np.float32),
                "f_n": box((pads,)),
                "cop": box((pads, 3)),
                "normal": box((pads, 3)),
                "f_t": box((pads, 3)),
                "gamma": box((pads,)),
                "h": box((pads,)),
                "in_contact": spaces.MultiBinary(pads),
                "slip": spaces.MultiBinary(pads),
            }
        )
        self.action_space = spaces.Box(-trust, trust, (n,), np.float64)
        self._last = None
        self._displacement = 0.0
        self.summary = None

    def _obs(self, full):
        o = {k: full[k] for k in _KEYS}
        o["taxels"] = np.nan_to_num(o["taxels"], nan=0.0)
        if self._grid:
            o["taxels"] = o["taxels"].reshape((self.n_pads,) + tuple(self._grid))
        o["in_contact"] = o["in_contact"].astype(np.int8)
        o["slip"] = o["slip"].astype(np.int8)
        return o

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        s = None if seed is None else int(seed) % (1 << 64)
        full, truth = self._core.reset(s)
        self._last, self._displacement, self.summary = full, truth["displacement"], None
        return self._obs(full), {"obs": full, "truth": truth}

    def step(self, action):
        self._send(action)
        return self._receive()

    def _send(self, action):
        a = np.clip(np.asarray(action, dtype=np.float64), self.action_space.low, self.action_space.high)
        self._core.send(a.tolist())

    def _receive(self):
        full, truth, end = self._core.receive()
        if end is not None:
            self.summary = json.loads(end)
            o = self.summary["outcome"]
            lost = o["result"] != "held"
            reward = -10.0 if lost else 0.0
            return self._obs(self._last), reward, bool(lost), not lost, {"obs": self._last, "summary": self.summary}
        moved = truth["displacement"] - self._displacement
        self._displacement = truth["displacement"]
        held = truth["pads_in_contact"] > 0 and truth["min_true_margin"] > 0.0
        reward = (1.0 if held else 0.0) - 1000.0 * max(moved, 0.0)
        self._last = full
        return self._obs(full), reward, False, False, {"obs": full, "truth": truth}

    def close(self):
        self._core.close()


class TactileGraspVecEnv:
    """``num_envs`` copies of :class:`TactileGraspEnv`, stepped together: each trial runs on
    its own Rust thread, so one ``step`` call runs every trial's control period in parallel
    (the GIL is released while they run). Observations are stacked along a leading axis;
    an environment whose episode ended is reset at once (its next seed is its last plus
    ``num_envs``) and ``infos["final_summary"][i]`` holds the finished episode's summary.
    """

    def __init__(self, scenario, num_envs):
        self.envs = [TactileGraspEnv(scenario) for _ in range(num_envs)]
        self.num_envs = num_envs
        self.single_observation_space = self.envs[0].observation_space
        self.single_action_space = self.envs[0].action_space
        self._seeds = list(range(num_envs))

    def _stack(self, obs):
        return {k: np.stack([o[k] for o in obs]) for k in obs[0]}

    def reset(self, *, seed=None):
        base = 0 if seed is None else int(seed)
        self._seeds = [base + i for i in range(self.num_envs)]
        obs = [e.reset(seed=s)[0] for e, s in zip(self.envs, self._seeds)]
        return self._stack(obs), {}

    def step(self, actions):
        actions = np.asarray(actions, dtype=np.float64)
        for e, a in zip(self.envs, actions):
            e._send(a)
        obs, rew, term, trunc, final = [], [], [], [], [None] * self.num_envs
        for i, e in enumerate(self.envs):
            o, r, te, tr, info = e._receive()
            if te or tr:
                final[i] = e.summary
                self._seeds[i] += self.num_envs
                o, _ = e.reset(seed=self._seeds[i])
            obs.append(o)
            rew.append(r)
            term.append(te)
            trunc.append(tr)
        return (self._stack(obs), np.array(rew), np.array(term), np.array(trunc),
                {"final_summary": final})

    def close(self):
        for e in self.envs:
            e.close()
