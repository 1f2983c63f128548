"""tactile-grasp from Python: run scenarios and Monte Carlo studies of tactile grasp
refinement, with the outcome, checks, time series and taxel maps as Python values.

    import tactile_grasp as tg
    r = tg.run_scenario("scenarios/slip.toml")
    r.passed, r.outcome["result"], r.timeseries["slip_mm"].max(), r.taxels.shape

Every run releases the GIL. Bad input raises a subclass of ``TactileGraspError`` (a
``ValueError``) whose message is the CLI's one-line error: ``HandError``,
``ScenarioError``, ``StudyError``, ``RunError``.
"""
import json
import os
from dataclasses import dataclass, field

import numpy as np

from . import _tactile_grasp as _native
from ._tactile_grasp import (
    HandError,
    RunError,
    ScenarioError,
    StudyError,
    TactileGraspError,
    __version__,
)

__all__ = [
    "run_scenario",
    "montecarlo",
    "load_hand",
    "validate",
    "ScenarioResult",
    "Trial",
    "TactileGraspError",
    "HandError",
    "ScenarioError",
    "StudyError",
    "RunError",
    "__version__",
]


def _path(p):
    return os.fspath(p)


@dataclass
class ScenarioResult:
    """One scenario run.

    summary: summary.json as a dict (``outcome``, ``checks``, ``estimation``, ...).
    passed: whether every expectation held.
    timeseries: timeseries.csv by column: float64 arrays (``time_s``, ``slip_mm``,
        ``pad0_fn_est_n``, ...), ``status`` a list of the controller's tick statuses.
    taxels: the sensed pressure maps, float32, Pa: ticks x pads x rows x cols when every
        pad has the same grid, else ticks x pads x taxels (NaN-padded).
    shear: with a 3-axis pad, the sensed tangential tractions, float32, Pa, pad frame:
        taxels' shape x 3 (NaN for pressure-only pads); else None.
    pads: (name, rows, cols) of each pad.
    python_seconds, python_ticks: with a Python controller, the wall time spent in Python
        (building each observation, the call, reading dq) and the ticks it was called.
    """

    summary: dict
    passed: bool
    timeseries: dict
    taxels: np.ndarray
    shear: object = None
    pads: list = field(default_factory=list)
    python_seconds: float = 0.0
    python_ticks: int = 0

    @property
    def outcome(self):
        """summary["outcome"]: result, held, displacement, margins, slip scores, ..."""
        return self.summary["outcome"]

    @property
    def checks(self):
        """summary["checks"]: each expectation with what was expected and measured."""
        return self.summary["checks"]


def run_scenario(path, controller=None, seed=None, quality=False, out=None):
    """Runs the scenario file at ``path`` (as ``tactile-grasp scenario``).

    controller: override the scenario's (``"open-loop"``, ``"grip"``, ``"gradient"``,
        ``"qp"``, ``"qp-lesson"``); seed: override its seed; quality: also record the
        per-tick Ferrari-Canny epsilon (``epsilon_est``, ``epsilon_true`` columns; several
        times slower); out: also write the run directory the CLI writes.
    """
    d = _native.run_scenario(
        _path(path), controller, seed, quality, None if out is None else _path(out)
    )
    taxels, shear = d["taxels"], d["shear"]
    pads = d["pads"]
    grids = {(r, c) for _, r, c in pads}
    if len(grids) == 1 and taxels.size:
        (r, c), = grids
        taxels = taxels.reshape(taxels.shape[0], taxels.shape[1], r, c)
        if shear is not None:
            shear = shear.reshape(shear.shape[0], shear.shape[1], r, c, 3)
    return ScenarioResult(
        summary=json.loads(d["summary"]),
        passed=d["passed"],
        timeseries=d["timeseries"],
        taxels=taxels,
        shear=shear,
        pads=pads,
        python_seconds=d["python_s"],
        python_ticks=d["python_ticks"],
    )


def montecarlo(path, trials=None, seed=None, jobs=None, controllers=None, out=None):
    """Runs a Monte Carlo study (as ``tactile-grasp montecarlo``; ``jobs`` threads, default
    one per core) into ``out`` (default a fresh temporary folder). Returns a dict:
    ``summary`` (summary.json), ``trials`` (the records of trials.jsonl, one dict per
    trial with every controller's result) and ``folder``.

    controllers: a list of built-in names (``"qp"``, ``"grip"``, ...) and Python
        controllers, paired on the same draws: an object with ``control(obs) -> dq`` is
        copied (``copy.deepcopy``) for every trial, a class (any callable) is called for
        every trial. Its name in the records is its ``name`` attribute, else its class
        name (letters, digits, ``_ . -``; not a built-in's name). An exception in a trial
        makes that trial's result for that controller an error; the study goes on.
        Python controllers run one at a time (the GIL), the physics in parallel.
    """
    summary, trials_jsonl, folder = _native.montecarlo(
        _path(path),
        trials,
        seed,
        jobs,
        None if controllers is None else list(controllers),
        None if out is None else _path(out),
    )
    return {
        "summary": json.loads(summary),
        "trials": [json.loads(l) for l in trials_jsonl.splitlines() if l.strip()],
        "folder": folder,
    }


class Trial:
    """One trial of a scenario stepped from Python at the control rate: a controller loop
    you write yourself.

        t = tg.Trial("scenarios/slip.toml", seed=1)
        while not t.done:
            t.step(my_controller(t.obs))       # dq: one value per joint, rad
        t.summary["outcome"]["result"]         # scoring, after the trial only

    The closing phase runs on construction; ``obs`` is then the first control tick's
    observation, the dict a Python controller's ``control(obs)`` gets (estimates, taxel
    readings, joint state and limits, the tick's dq bounds, contact Jacobians, the plan,
    the settings), never the ground truth. ``step(dq)`` changes the joint targets by dq
    (clipped to the tick's bounds) and runs one control period to the next tick. When the
    trial ends, ``done`` is true, ``obs`` is None and ``summary`` is summary.json as a dict:
    the ground truth (outcome, true slip, margins) reaches Python only then. The trial runs
    on its own thread; ``close()`` stops it early.
    """

    def __init__(self, scenario, seed=None):
        self._core = _native.EnvCore(_path(scenario))
        self._obs, _ = self._core.reset(seed)  # the tick's truth is dropped here
        self.summary = None

    @property
    def obs(self):
        """The current control tick's observation (None once the trial has ended)."""
        return self._obs

    @property
    def done(self):
        """Whether the trial has ended."""
        return self.summary is not None

    def step(self, dq):
        """Applies dq (n finite values, rad, clipped to ``obs["lo"]``/``obs["hi"]``) and
        runs to the next control tick; returns the new observation (None at the end)."""
        if self.done:
            raise RunError("the trial has ended")
        dq = np.clip(np.asarray(dq, dtype=np.float64), self._obs["lo"], self._obs["hi"])
        obs, _, end = self._core.step(dq.tolist())
        self._obs = obs
        if end is not None:
            self.summary = json.loads(end)
        return obs

    def close(self):
        """Stops the trial if it is still running."""
        self._core.close()


def load_hand(path):
    """Loads a hand description (hand.toml with its URDF or MJCF): name, format, joints
    (name, kind, limits, servo gains), pads (name, link, taxel grid), poses, warnings."""
    return _native.load_hand(_path(path))


def validate(path):
    """Checks a scenario file and every asset it names without running it; returns the
    loaders' warnings, raises ScenarioError or HandError with the CLI's message."""
    return _native.validate(_path(path))
