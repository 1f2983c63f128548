"""The Gymnasium environment: one episode of slip.toml under a zero policy (the open loop).
python examples/python/gym_env.py"""
import numpy as np
from tactile_grasp.gym import TactileGraspEnv

env = TactileGraspEnv("scenarios/slip.toml")
obs, info = env.reset(seed=0)
total, steps = 0.0, 0
while True:
    obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
    total, steps = total + reward, steps + 1
    if terminated or truncated:
        break
print(f"{steps} steps, return {total:.1f}, {'terminated' if terminated else 'truncated'}:",
      env.summary["outcome"]["result"])
env.close()
