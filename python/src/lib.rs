//! `tactile_grasp._tactile_grasp`: the Rust side of the Python module. The package's
//! `__init__.py` re-exports these functions with Python-friendly results (dicts from the
//! JSON this side returns, numpy arrays for the series and the taxels).
//!
//! Every run releases the GIL. Errors are Python exceptions carrying the CLI's one-line
//! message: `HandError` (a hand.toml, URDF or MJCF), `ScenarioError` (a scenario file),
//! `StudyError` (a Monte Carlo study), `RunError` (a run that could not complete), all
//! subclasses of `TactileGraspError` (itself a `ValueError`).

use numpy::{IntoPyArray, PyArray1, PyArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::{Path, PathBuf};
use tactile_grasp::refine::ControllerKind;
use tactile_grasp::runner::Recording;

create_exception!(_tactile_grasp, TactileGraspError, PyValueError);
create_exception!(_tactile_grasp, HandError, TactileGraspError);
create_exception!(_tactile_grasp, ScenarioError, TactileGraspError);
create_exception!(_tactile_grasp, StudyError, TactileGraspError);
create_exception!(_tactile_grasp, RunError, TactileGraspError);

fn scenario_err(e: impl std::fmt::Display) -> PyErr {
    ScenarioError::new_err(e.to_string())
}

/// A controller by the name the CLI uses (`open-loop`, `grip`, `gradient`, `qp`,
/// `qp-lesson`).
fn controller_kind(name: &str) -> PyResult<ControllerKind> {
    name.parse()
        .map_err(|e: tactile_grasp::refine::UnknownController| {
            ScenarioError::new_err(e.to_string())
        })
}

/// Loads a hand (`hand.toml`): its name, format, joints, pads and the loader's warnings.
#[pyfunction]
fn load_hand(py: Python<'_>, path: PathBuf) -> PyResult<Py<PyAny>> {
    let hand = py
        .detach(|| tactile_grasp::model::HandModel::load(&path))
        .map_err(|e| HandError::new_err(e.to_string()))?;
    let d = PyDict::new(py);
    d.set_item("name", &hand.name)?;
    d.set_item(
        "format",
        match hand.format {
            tactile_grasp::model::ModelFormat::Urdf => "urdf",
            tactile_grasp::model::ModelFormat::Mjcf => "mjcf",
        },
    )?;
    let joints = PyList::empty(py);
    for (j, a) in hand.joints.iter().zip(&hand.actuators) {
        let jd = PyDict::new(py);
        jd.set_item("name", &j.name)?;
        jd.set_item(
            "kind",
            match j.kind {
                tactile_grasp::model::JointKind::Revolute => "revolute",
                tactile_grasp::model::JointKind::Prismatic => "prismatic",
            },
        )?;
        jd.set_item("lower", j.lower)?;
        jd.set_item("upper", j.upper)?;
        jd.set_item("stiffness", a.stiffness)?;
        jd.set_item("damping", a.damping)?;
        jd.set_item("max_torque", a.max_torque)?;
        joints.append(jd)?;
    }
    d.set_item("joints", joints)?;
    let pads = PyList::empty(py);
    for p in &hand.pads {
        let pd = PyDict::new(py);
        pd.set_item("name", &p.name)?;
        pd.set_item("link", &p.link)?;
        pd.set_item("rows", p.taxels.rows)?;
        pd.set_item("cols", p.taxels.cols)?;
        pd.set_item("three_axis", p.taxels.three_axis)?;
        pads.append(pd)?;
    }
    d.set_item("pads", pads)?;
    d.set_item("poses", hand.poses.keys().cloned().collect::<Vec<_>>())?;
    d.set_item("warnings", &hand.warnings)?;
    Ok(d.into_any().unbind())
}

/// A controller written in Python: an object with a `control(obs) -> dq` method, called
/// at the control rate with what a real controller may see (never the ground truth):
///
/// - `time`, `period` (s); `q`, `targets`, `lower`, `upper` (n joints, rad);
/// - `lo`, `hi`: the tick's bounds on Δq (the joint limits on the targets, within the
///   trust region), as the built-in controllers use them;
/// - per pad (P): `in_contact`, `f_n` (N), `cop`, `normal`, `f_t` (P × 3, palm frame),
///   `gamma` (N), `h`, `slip` (the tactile estimates, averaged over the period);
/// - the local model at the measured q: `active` (planned and in contact), `jc`
///   (P × 3 × n contact Jacobians at the centres of pressure), `cost`;
/// - the plan: `c_des` (P × 3, NaN where a pad has none), `n_des`;
/// - `config`: `trust_region`, `grip_step`, `trigger`, `rate_divisor`, `mu` (the prior).
///
/// It returns Δq (n finite values) for the joint targets. An exception, or a wrong or
/// non-finite Δq, stops using it: the rest of the trial holds and the run raises.
struct PyController {
    obj: Py<PyAny>,
    observer: Observer,
    error: Option<PyErr>,
    /// The error's one-line text (type and message), for [`Controller::failure`].
    ///
    /// [`Controller::failure`]: tactile_grasp::refine::Controller::failure
    error_text: Option<String>,
    /// Wall time inside Python (the call, building the observation and reading Δq), s.
    python_s: f64,
    ticks: u64,
}

impl PyController {
    fn new(
        obj: Py<PyAny>,
        hand: &tactile_grasp::model::HandModel,
        cfg: tactile_grasp::refine::ControllerConfig,
        mu: f64,
    ) -> Self {
        PyController {
            obj,
            observer: Observer::new(hand, cfg, mu),
            error: None,
            error_text: None,
            python_s: 0.0,
            ticks: 0,
        }
    }
}

/// What a controller may see at a tick, gathered without the GIL (see [`PyController`]).
#[derive(Clone, Debug, Default)]
struct ObsData {
    time: f64,
    period: f64,
    q: Vec<f64>,
    targets: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    in_contact: Vec<bool>,
    slip: Vec<bool>,
    f_n: Vec<f64>,
    gamma: Vec<f64>,
    h: Vec<f64>,
    cop: Vec<[f64; 3]>,
    normal: Vec<[f64; 3]>,
    f_t: Vec<[f64; 3]>,
    active: Vec<bool>,
    /// pads × 3 × n, row-major.
    jc: Vec<f64>,
    cost: f64,
    c_des: Vec<[f64; 3]>,
    n_des: Vec<[f64; 3]>,
    /// pads × taxels (the largest pad's count; NaN-padded), Pa.
    taxels: Vec<f32>,
    max_taxels: usize,
    trust_region: f64,
    grip_step: f64,
    trigger: f64,
    rate_divisor: usize,
    mu: f64,
}

/// The hand's model of a tick: forward kinematics and the local model at the measured q.
struct Observer {
    cfg: tactile_grasp::refine::ControllerConfig,
    kin: tactile_grasp::model::Kinematics,
    poses: tactile_grasp::model::LinkPoses,
    model: tactile_grasp::refine::LocalModel,
    pad_bodies: Vec<usize>,
    pitches: Vec<f64>,
    stiffness: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    mu: f64,
}

impl Observer {
    fn new(
        hand: &tactile_grasp::model::HandModel,
        cfg: tactile_grasp::refine::ControllerConfig,
        mu: f64,
    ) -> Self {
        let pad_bodies: Vec<usize> = hand.pads.iter().map(|p| p.body).collect();
        Observer {
            kin: tactile_grasp::model::Kinematics::new(hand),
            poses: Default::default(),
            model: tactile_grasp::refine::LocalModel::new(pad_bodies.len(), hand.num_joints()),
            pitches: tactile_grasp::tactile::pad_pitches(hand),
            pad_bodies,
            stiffness: hand.actuators.iter().map(|a| a.stiffness).collect(),
            lower: hand.joints.iter().map(|j| j.lower).collect(),
            upper: hand.joints.iter().map(|j| j.upper).collect(),
            cfg,
            mu,
        }
    }

    /// The observation of `input` (`None` when the joint angles are not finite).
    fn observe(&mut self, input: &tactile_grasp::refine::ControlInput) -> Option<ObsData> {
        if !input.q.iter().all(|v| v.is_finite()) {
            return None;
        }
        self.kin.forward(input.q, &mut self.poses);
        self.model.update(
            &self.kin,
            &self.poses,
            &self.pad_bodies,
            &self.pitches,
            &self.stiffness,
            input.contacts,
            input.plan,
            &self.cfg.cost,
        );
        let n = input.q.len();
        let tr = self.cfg.trust_region;
        let bounds: Vec<(f64, f64)> = (0..n)
            .map(|j| {
                tactile_grasp::refine::dq_bounds(self.lower[j], self.upper[j], input.targets[j], tr)
            })
            .collect();
        let c = input.contacts;
        let mut jc = Vec::with_capacity(c.len() * 3 * n);
        for j in &self.model.jc {
            for r in 0..3 {
                for k in 0..n {
                    jc.push(j[(r, k)]);
                }
            }
        }
        let max_taxels = input
            .readings
            .iter()
            .map(|r| r.pressure().len())
            .max()
            .unwrap_or(0);
        let mut taxels = Vec::with_capacity(input.readings.len() * max_taxels);
        for r in input.readings {
            let p = r.pressure();
            taxels.extend(p.iter().map(|v| *v as f32));
            taxels.extend(std::iter::repeat_n(f32::NAN, max_taxels - p.len()));
        }
        Some(ObsData {
            time: input.time,
            period: input.period,
            q: input.q.to_vec(),
            targets: input.targets.to_vec(),
            lower: self.lower.clone(),
            upper: self.upper.clone(),
            lo: bounds.iter().map(|b| b.0).collect(),
            hi: bounds.iter().map(|b| b.1).collect(),
            in_contact: c.iter().map(|e| e.in_contact).collect(),
            slip: c.iter().map(|e| e.slip).collect(),
            f_n: c.iter().map(|e| e.f_n).collect(),
            gamma: c.iter().map(|e| e.gamma).collect(),
            h: c.iter().map(|e| e.h).collect(),
            cop: c.iter().map(|e| e.cop.coords.into()).collect(),
            normal: c.iter().map(|e| e.normal.into()).collect(),
            f_t: c.iter().map(|e| e.f_t.into()).collect(),
            active: self.model.active.clone(),
            jc,
            cost: if self.model.cost.is_finite() {
                self.model.cost
            } else {
                0.0
            },
            c_des: input
                .plan
                .c_des
                .iter()
                .map(|c| c.map_or([f64::NAN; 3], |c| c.coords.into()))
                .collect(),
            n_des: input.plan.n_des.iter().map(|n| (*n).into()).collect(),
            taxels,
            max_taxels,
            trust_region: tr,
            grip_step: self.cfg.grip_step,
            trigger: self.cfg.trigger,
            rate_divisor: self.cfg.rate_divisor,
            mu: self.mu,
        })
    }
}

impl ObsData {
    /// As a dict of numpy arrays.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        use numpy::PyArray2;
        let n = self.q.len();
        let pads = self.f_n.len();
        let d = PyDict::new(py);
        let v = |x: &Vec<f64>| x.clone().into_pyarray(py);
        let m3 = |rows: &Vec<[f64; 3]>| -> PyResult<Bound<'py, PyArray2<f64>>> {
            let flat: Vec<f64> = rows.iter().flatten().copied().collect();
            flat.into_pyarray(py).reshape([rows.len(), 3])
        };
        d.set_item("time", self.time)?;
        d.set_item("period", self.period)?;
        d.set_item("q", v(&self.q))?;
        d.set_item("targets", v(&self.targets))?;
        d.set_item("lower", v(&self.lower))?;
        d.set_item("upper", v(&self.upper))?;
        d.set_item("lo", v(&self.lo))?;
        d.set_item("hi", v(&self.hi))?;
        d.set_item("in_contact", self.in_contact.clone().into_pyarray(py))?;
        d.set_item("slip", self.slip.clone().into_pyarray(py))?;
        d.set_item("f_n", v(&self.f_n))?;
        d.set_item("gamma", v(&self.gamma))?;
        d.set_item("h", v(&self.h))?;
        d.set_item("cop", m3(&self.cop)?)?;
        d.set_item("normal", m3(&self.normal)?)?;
        d.set_item("f_t", m3(&self.f_t)?)?;
        d.set_item("active", self.active.clone().into_pyarray(py))?;
        d.set_item(
            "jc",
            self.jc.clone().into_pyarray(py).reshape([pads, 3, n])?,
        )?;
        d.set_item("cost", self.cost)?;
        d.set_item("c_des", m3(&self.c_des)?)?;
        d.set_item("n_des", m3(&self.n_des)?)?;
        d.set_item(
            "taxels",
            self.taxels
                .clone()
                .into_pyarray(py)
                .reshape([pads, self.max_taxels])?,
        )?;
        let cfg = PyDict::new(py);
        cfg.set_item("trust_region", self.trust_region)?;
        cfg.set_item("grip_step", self.grip_step)?;
        cfg.set_item("trigger", self.trigger)?;
        cfg.set_item("rate_divisor", self.rate_divisor)?;
        cfg.set_item("mu", self.mu)?;
        d.set_item("config", cfg)?;
        Ok(d)
    }
}

impl tactile_grasp::refine::Controller for PyController {
    fn name(&self) -> &'static str {
        "python"
    }
    fn rate_divisor(&self) -> usize {
        self.observer.cfg.rate_divisor
    }
    fn control(
        &mut self,
        input: &tactile_grasp::refine::ControlInput,
        delta: &mut [f64],
    ) -> tactile_grasp::refine::ControlOutput {
        delta.fill(0.0);
        let hold = stepped(&[], 0.0);
        if self.error.is_some() {
            return hold;
        }
        let Some(obs) = self.observer.observe(input) else {
            return hold;
        };
        let t = std::time::Instant::now();
        let dq: Result<Vec<f64>, (PyErr, String)> = Python::attach(|py| {
            let call = || -> PyResult<Vec<f64>> {
                let out = self.obj.call_method1(py, "control", (obs.to_dict(py)?,))?;
                let dq: Vec<f64> = out.extract(py)?;
                check_dq(&dq, delta.len())?;
                Ok(dq)
            };
            call().map_err(|e| {
                let text = e.to_string();
                (e, text)
            })
        });
        self.python_s += t.elapsed().as_secs_f64();
        self.ticks += 1;
        match dq {
            Ok(dq) => {
                delta.copy_from_slice(&dq);
                stepped(&dq, obs.cost)
            }
            Err((e, text)) => {
                self.error = Some(e);
                self.error_text = Some(text);
                hold
            }
        }
    }
    fn reset(&mut self) {}
    fn failure(&self) -> Option<String> {
        self.error_text.clone()
    }
}

/// What an outside controller's tick did: a step when it changed a target, else a hold
/// (`stepped(&[], 0.0)`: a hold at no cost).
fn stepped(dq: &[f64], cost: f64) -> tactile_grasp::refine::ControlOutput {
    use tactile_grasp::refine::ControlStatus;
    tactile_grasp::refine::ControlOutput {
        status: if dq.iter().any(|v| *v != 0.0) {
            ControlStatus::Step
        } else {
            ControlStatus::Hold
        },
        cost,
    }
}

/// A Δq must have one finite value per joint.
fn check_dq(dq: &[f64], n: usize) -> PyResult<()> {
    if dq.len() != n || !dq.iter().all(|v| v.is_finite()) {
        return Err(RunError::new_err(format!(
            "the Python controller returned {} values{} (expected {n} finite joint-target changes)",
            dq.len(),
            if dq.iter().all(|v| v.is_finite()) {
                ""
            } else {
                ", not all finite"
            },
        )));
    }
    Ok(())
}

/// What the environment's trial thread sends at each control tick and at the end.
enum EnvMsg {
    Tick(Box<ObsData>, tactile_grasp::runner::TickTruth),
    End(Result<String, String>),
}

/// The controller of an environment's trial: it sends each tick's observation (and the
/// scoring side's truth, gathered by the trial's tick observer) to the environment and
/// applies the action it gets back. Runs on the trial's own thread.
struct ChannelController {
    observer: Observer,
    truth: std::sync::Arc<std::sync::Mutex<Option<tactile_grasp::runner::TickTruth>>>,
    to_env: std::sync::mpsc::SyncSender<EnvMsg>,
    from_env: std::sync::mpsc::Receiver<Vec<f64>>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

impl tactile_grasp::refine::Controller for ChannelController {
    fn name(&self) -> &'static str {
        "python-env"
    }
    fn rate_divisor(&self) -> usize {
        self.observer.cfg.rate_divisor
    }
    fn control(
        &mut self,
        input: &tactile_grasp::refine::ControlInput,
        delta: &mut [f64],
    ) -> tactile_grasp::refine::ControlOutput {
        use std::sync::atomic::Ordering;
        delta.fill(0.0);
        let hold = stepped(&[], 0.0);
        let obs = self.observer.observe(input).unwrap_or_default();
        let truth = self
            .truth
            .lock()
            .map(|t| {
                t.unwrap_or(tactile_grasp::runner::TickTruth {
                    time: input.time,
                    displacement: 0.0,
                    min_true_margin: 0.0,
                    pads_in_contact: 0,
                })
            })
            .unwrap_or_else(|_| unreachable!("the observer never panics holding the lock"));
        let cost = obs.cost;
        if self
            .to_env
            .send(EnvMsg::Tick(Box::new(obs), truth))
            .is_err()
        {
            self.stop.store(true, Ordering::SeqCst);
            return hold;
        }
        match self.from_env.recv() {
            Ok(a) if a.len() == delta.len() && a.iter().all(|v| v.is_finite()) => {
                delta.copy_from_slice(&a);
                stepped(&a, cost)
            }
            _ => {
                // The environment is gone (reset or closed): stop the trial.
                self.stop.store(true, Ordering::SeqCst);
                hold
            }
        }
    }
    fn reset(&mut self) {}
}

struct EnvWorker {
    to_trial: std::sync::mpsc::SyncSender<Vec<f64>>,
    /// In a mutex only to make the environment `Sync` (it is used by one thread at a time).
    from_trial: std::sync::Mutex<std::sync::mpsc::Receiver<EnvMsg>>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl Drop for EnvWorker {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::SeqCst);
        // Unblock the trial: a closed action channel makes its controller stop it.
        let (dead, _) = std::sync::mpsc::sync_channel(0);
        self.to_trial = dead;
        let rx = match self.from_trial.get_mut() {
            Ok(rx) => rx,
            Err(p) => p.into_inner(),
        };
        while rx.try_recv().is_ok() {}
        if let Some(h) = self.handle.take() {
            // Drain until the trial's thread has seen the closed channel and ended.
            while !h.is_finished() {
                let _ = rx.recv_timeout(std::time::Duration::from_millis(5));
            }
            let _ = h.join();
        }
    }
}

/// What `EnvCore::step` returns: the next observation (None at the end), that tick's
/// truth, and the end's summary JSON (None before the end).
type StepResult = (Option<Py<PyAny>>, Py<PyAny>, Option<String>);

/// The Rust side of `tactile_grasp.gym.TactileGraspEnv`: one scenario trial at a time on
/// its own thread, stepped one control tick per `step`.
#[pyclass(module = "tactile_grasp._tactile_grasp")]
struct EnvCore {
    scenario: tactile_grasp::scenario::LoadedScenario,
    worker: Option<EnvWorker>,
    last: Option<Box<ObsData>>,
}

#[pymethods]
impl EnvCore {
    #[new]
    fn new(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let scenario = py
            .detach(|| tactile_grasp::scenario::load(&path))
            .map_err(scenario_err)?;
        Ok(EnvCore {
            scenario,
            worker: None,
            last: None,
        })
    }

    /// (joints, pads, taxels per pad, the grid of each pad, joint limits, trust region,
    /// duration, control period).
    #[allow(clippy::type_complexity)]
    fn layout(
        &self,
    ) -> PyResult<(
        usize,
        usize,
        usize,
        Vec<(usize, usize)>,
        Vec<f64>,
        Vec<f64>,
        f64,
        f64,
        f64,
    )> {
        let h = &self.scenario.hand;
        let cfg = self
            .scenario
            .spec
            .controller_config()
            .map_err(|e| RunError::new_err(e.to_string()))?;
        let grids: Vec<(usize, usize)> = h
            .pads
            .iter()
            .map(|p| (p.taxels.rows, p.taxels.cols))
            .collect();
        let max = grids.iter().map(|(r, c)| r * c).max().unwrap_or(0);
        Ok((
            h.num_joints(),
            h.pads.len(),
            max,
            grids,
            h.joints.iter().map(|j| j.lower).collect(),
            h.joints.iter().map(|j| j.upper).collect(),
            cfg.trust_region,
            self.scenario.spec.duration,
            self.scenario.spec.world.dt * cfg.rate_divisor as f64,
        ))
    }

    /// Starts a trial (closing phase included) with `seed` (default the scenario's) and
    /// returns the first control tick's observation and truth.
    #[pyo3(signature = (seed=None))]
    fn reset(&mut self, py: Python<'_>, seed: Option<u64>) -> PyResult<(Py<PyAny>, Py<PyAny>)> {
        self.worker = None;
        let mut sc = tactile_grasp::scenario::LoadedScenario {
            path: self.scenario.path.clone(),
            spec: self.scenario.spec.clone(),
            hand: self.scenario.hand.clone(),
        };
        if let Some(s) = seed {
            sc.spec.seed = s;
        }
        let (to_env, from_trial) = std::sync::mpsc::sync_channel(1);
        let (to_trial, from_env) = std::sync::mpsc::sync_channel(1);
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let stop2 = stop.clone();
        let handle = std::thread::spawn(move || {
            let end = to_env.clone();
            let result = (|| -> Result<String, String> {
                let hand = &sc.hand;
                let setup = sc.spec.setup(hand).map_err(|e| e.to_string())?;
                let mut cfg = sc.spec.trial(hand).map_err(|e| e.to_string())?;
                cfg.record = Recording {
                    grasp_quality: true,
                    ..Recording::default()
                };
                let truth = std::sync::Arc::new(std::sync::Mutex::new(None));
                let mut ctl = ChannelController {
                    observer: Observer::new(
                        hand,
                        sc.spec.controller_config().map_err(|e| e.to_string())?,
                        sc.spec.controller.prior_mu(),
                    ),
                    truth: truth.clone(),
                    to_env,
                    from_env,
                    stop: stop2.clone(),
                };
                let mut trial =
                    tactile_grasp::runner::Trial::start_until(hand, &setup, &cfg, &mut ctl, &stop2)
                        .map_err(|e| e.to_string())?;
                trial.observe_ticks(Box::new(move |t| {
                    if let Ok(mut slot) = truth.lock() {
                        *slot = Some(*t);
                    }
                }));
                while !stop2.load(std::sync::atomic::Ordering::SeqCst) {
                    if !trial.step().map_err(|e| e.to_string())? {
                        break;
                    }
                }
                let outcome = trial.finish();
                let checks = sc
                    .spec
                    .expect
                    .check(&outcome, &sc.spec.perturbation_times());
                Ok(
                    tactile_grasp::report::summary(&sc.path, &sc.spec, &outcome, &checks)
                        .to_string(),
                )
            })();
            let _ = end.send(EnvMsg::End(result));
        });
        self.worker = Some(EnvWorker {
            to_trial,
            from_trial: std::sync::Mutex::new(from_trial),
            stop,
            handle: Some(handle),
        });
        match self.next(py)? {
            (Some(obs), truth, None) => Ok((obs, truth)),
            (_, _, Some(end)) => Err(RunError::new_err(format!(
                "the trial ended before its first control tick: {end}"
            ))),
            _ => Err(RunError::new_err("the trial sent nothing")),
        }
    }

    /// Applies `action` (Δq, one finite value per joint) and runs to the next control
    /// tick: (observation or None at the end, truth, the end's summary JSON or None).
    fn step(&mut self, py: Python<'_>, action: Vec<f64>) -> PyResult<StepResult> {
        let Some(w) = &self.worker else {
            return Err(RunError::new_err("step() before reset()"));
        };
        check_dq(&action, self.scenario.hand.num_joints())?;
        if w.to_trial.send(action).is_err() {
            return Err(RunError::new_err("the trial has ended: call reset()"));
        }
        self.next(py)
    }

    /// The first half of `step`: hands `action` to the trial and returns at once (the
    /// trial runs its control period on its own thread). `receive` is the second half. A
    /// vector of environments sends every action first, then receives: the trials run in
    /// parallel.
    fn send(&mut self, action: Vec<f64>) -> PyResult<()> {
        let Some(w) = &self.worker else {
            return Err(RunError::new_err("send() before reset()"));
        };
        check_dq(&action, self.scenario.hand.num_joints())?;
        w.to_trial
            .send(action)
            .map_err(|_| RunError::new_err("the trial has ended: call reset()"))
    }

    /// The second half of `step` (see `send`): waits for the next control tick, GIL
    /// released.
    fn receive(&mut self, py: Python<'_>) -> PyResult<StepResult> {
        if self.worker.is_none() {
            return Err(RunError::new_err("receive() before reset()"));
        }
        self.next(py)
    }

    /// Stops the running trial, if any.
    fn close(&mut self) {
        self.worker = None;
    }
}

impl EnvCore {
    fn next(&mut self, py: Python<'_>) -> PyResult<StepResult> {
        let w = self.worker.as_ref().expect("a worker");
        let msg = py.detach(|| match w.from_trial.lock() {
            Ok(rx) => rx.recv().map_err(|_| ()),
            Err(_) => Err(()),
        });
        let truth_dict = |t: &tactile_grasp::runner::TickTruth| -> PyResult<Py<PyAny>> {
            let d = PyDict::new(py);
            d.set_item("time", t.time)?;
            d.set_item("displacement", t.displacement)?;
            d.set_item("min_true_margin", t.min_true_margin)?;
            d.set_item("pads_in_contact", t.pads_in_contact)?;
            Ok(d.into_any().unbind())
        };
        match msg {
            Ok(EnvMsg::Tick(obs, truth)) => {
                let o = obs.to_dict(py)?.into_any().unbind();
                self.last = Some(obs);
                Ok((Some(o), truth_dict(&truth)?, None))
            }
            Ok(EnvMsg::End(Ok(summary))) => {
                self.worker = None;
                let t = PyDict::new(py).into_any().unbind();
                Ok((None, t, Some(summary)))
            }
            Ok(EnvMsg::End(Err(e))) => {
                self.worker = None;
                Err(RunError::new_err(e))
            }
            Err(_) => {
                self.worker = None;
                Err(RunError::new_err("the trial's thread stopped unexpectedly"))
            }
        }
    }
}

/// Checks a scenario and every asset it names without running it (as `tactile-grasp
/// validate`); returns the loaders' warnings.
#[pyfunction]
fn validate(py: Python<'_>, path: PathBuf) -> PyResult<Vec<String>> {
    py.detach(|| {
        let sc = tactile_grasp::scenario::load(&path).map_err(scenario_err)?;
        let text = std::fs::read_to_string(&path).unwrap_or_default();
        let located = |e: tactile_grasp::validate::FieldError| {
            scenario_err(tactile_grasp::scenario::ScenarioError::field(
                &path, &text, e,
            ))
        };
        sc.spec.setup(&sc.hand).map_err(located)?;
        sc.spec.trial(&sc.hand).map_err(located)?;
        Ok(sc.hand.warnings.clone())
    })
}

/// Runs one scenario (as `tactile-grasp scenario`). Returns a dict: `summary` (the JSON
/// text of summary.json), `passed`, `timeseries` (column name → numpy array; `status` a
/// list of names), `taxels` (float32, ticks × pads × taxels, Pa, NaN-padded), `pads`
/// (name, rows, cols per pad). With `out`, also writes the run directory the CLI writes.
#[pyfunction]
#[pyo3(signature = (path, controller=None, seed=None, quality=false, out=None))]
fn run_scenario(
    py: Python<'_>,
    path: PathBuf,
    controller: Option<Bound<'_, PyAny>>,
    seed: Option<u64>,
    quality: bool,
    out: Option<PathBuf>,
) -> PyResult<Py<PyAny>> {
    // A name picks a built-in controller; an object with `control` is a Python one.
    let (kind, python) = match &controller {
        None => (None, None),
        Some(c) => match c.extract::<String>() {
            Ok(name) => (Some(controller_kind(&name)?), None),
            Err(_) if c.hasattr("control")? => (None, Some(c.clone().unbind())),
            Err(_) => {
                return Err(ScenarioError::new_err(
                    "controller: expected a controller name or an object with a control(obs) method",
                ));
            }
        },
    };
    let (summary, run, csv, pads, python_s, python_ticks) = py.detach(|| -> PyResult<_> {
        let mut sc = tactile_grasp::scenario::load(&path).map_err(scenario_err)?;
        if let Some(c) = kind {
            sc.spec.controller.name = c;
        }
        if let Some(s) = seed {
            sc.spec.seed = s;
        }
        let record = if quality {
            Recording::ALL
        } else {
            Recording::SCENARIO
        };
        let stop = std::sync::atomic::AtomicBool::new(false);
        let (run, python_s, python_ticks) = match python {
            None => (
                tactile_grasp::scenario::execute_with(&sc, &stop, record)
                    .map_err(|e| RunError::new_err(e.to_string()))?,
                0.0,
                0,
            ),
            Some(obj) => {
                let cfg = sc
                    .spec
                    .controller_config()
                    .map_err(|e| RunError::new_err(e.to_string()))?;
                let mut ctl = PyController::new(obj, &sc.hand, cfg, sc.spec.controller.prior_mu());
                let run = tactile_grasp::scenario::execute_controller(&sc, &mut ctl, record);
                // The controller's own exception, with its type, before the run's error.
                if let Some(e) = ctl.error.take() {
                    return Err(e);
                }
                let run = run.map_err(|e| RunError::new_err(e.to_string()))?;
                (run, ctl.python_s, ctl.ticks)
            }
        };
        let summary = tactile_grasp::report::summary(&path, &sc.spec, &run.outcome, &run.checks);
        if let Some(dir) = &out {
            write_dir(dir, &summary, &run, &sc)?;
        }
        let csv = tactile_grasp::report::timeseries_csv(&run.outcome);
        let pads: Vec<(String, usize, usize)> = sc
            .hand
            .pads
            .iter()
            .map(|p| (p.name.clone(), p.taxels.rows, p.taxels.cols))
            .collect();
        Ok((summary.to_string(), run, csv, pads, python_s, python_ticks))
    })?;
    let d = PyDict::new(py);
    d.set_item("summary", summary)?;
    d.set_item("passed", run.passed())?;
    d.set_item("timeseries", columns(py, &csv)?)?;
    let (n_pads, n_taxels) = run.outcome.taxel_shape;
    let ticks = run
        .outcome
        .taxels
        .len()
        .checked_div(n_pads * n_taxels)
        .unwrap_or(0);
    let taxels = run.outcome.taxels.clone().into_pyarray(py);
    d.set_item("taxels", taxels.reshape([ticks, n_pads, n_taxels])?)?;
    if run.outcome.taxel_shear.is_empty() {
        d.set_item("shear", py.None())?;
    } else {
        let shear = run.outcome.taxel_shear.clone().into_pyarray(py);
        d.set_item("shear", shear.reshape([ticks, n_pads, n_taxels, 3])?)?;
    }
    d.set_item("pads", pads)?;
    d.set_item("python_s", python_s)?;
    d.set_item("python_ticks", python_ticks)?;
    Ok(d.into_any().unbind())
}

fn write_dir(
    dir: &Path,
    summary: &serde_json::Value,
    run: &tactile_grasp::scenario::ScenarioRun,
    sc: &tactile_grasp::scenario::LoadedScenario,
) -> PyResult<()> {
    let io = |e: tactile_grasp::report::ReportError| RunError::new_err(e.to_string());
    tactile_grasp::report::prepare_dir(dir).map_err(io)?;
    tactile_grasp::report::write_run(dir, summary, &run.outcome).map_err(io)?;
    let names: Vec<String> = sc.hand.pads.iter().map(|p| p.name.clone()).collect();
    tactile_grasp::plots::write_plots(dir, &run.outcome, &names, &sc.spec.perturbation_times())
        .map_err(|e| RunError::new_err(format!("{}: {e}", dir.display())))?;
    Ok(())
}

/// timeseries.csv as columns: numbers as float64 arrays, `status` as a list of names.
fn columns<'py>(py: Python<'py>, csv: &str) -> PyResult<Bound<'py, PyDict>> {
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let mut num: Vec<Vec<f64>> = vec![Vec::new(); head.len()];
    let mut text: Vec<String> = Vec::new();
    let status = head.iter().position(|h| *h == "status");
    for l in lines {
        for (k, v) in l.split(',').enumerate() {
            if Some(k) == status {
                text.push(v.to_string());
            } else if k < num.len() {
                num[k].push(v.parse().unwrap_or(f64::NAN));
            }
        }
    }
    let d = PyDict::new(py);
    for (k, h) in head.iter().enumerate() {
        if Some(k) == status {
            d.set_item(*h, text.clone())?;
        } else {
            let a: Bound<'py, PyArray1<f64>> = std::mem::take(&mut num[k]).into_pyarray(py);
            d.set_item(*h, a)?;
        }
    }
    Ok(d)
}

/// A study's controller from Python: a built-in's name, or a Python controller. An object
/// with `control(obs)` is copied (`copy.deepcopy`) for every trial; any other callable (a
/// class) is called with no arguments for every trial and must give such an object. Its
/// name is its `name` attribute when that is a string, else its class's (or the
/// callable's) `__name__`.
fn study_controller(
    py: Python<'_>,
    i: usize,
    c: &Bound<'_, PyAny>,
) -> PyResult<tactile_grasp::refine::ControllerChoice> {
    use tactile_grasp::refine::ControllerChoice;
    let bad = |m: String| StudyError::new_err(format!("controllers.{i}: {m}"));
    if let Ok(name) = c.extract::<String>() {
        return controller_kind(&name)
            .map(Into::into)
            .map_err(|e| bad(e.value(py).to_string()));
    }
    // A class has `control` too (unbound): it is a factory, not an instance.
    let per_trial_copy = !c.is_instance_of::<pyo3::types::PyType>() && c.hasattr("control")?;
    if !per_trial_copy && !c.is_callable() {
        return Err(bad(
            "expected a controller name, an object with a control(obs) method, or a class making one"
                .into(),
        ));
    }
    let name = match c
        .getattr("name")
        .ok()
        .and_then(|n| n.extract::<String>().ok())
    {
        Some(n) => n,
        None if per_trial_copy => c.get_type().name()?.to_string(),
        None => c.getattr("__name__")?.extract::<String>()?,
    };
    let proto = c.clone().unbind();
    let deepcopy = py.import("copy")?.getattr("deepcopy")?.unbind();
    let build = move |hand: &tactile_grasp::model::HandModel,
                      cfg: &tactile_grasp::refine::ControllerConfig,
                      mu: f64|
          -> Box<dyn tactile_grasp::refine::Controller> {
        let (obj, err) = Python::attach(|py| {
            let made = if per_trial_copy {
                deepcopy.call1(py, (proto.clone_ref(py),))
            } else {
                proto.call0(py)
            };
            match made {
                Ok(o) => (o, None),
                Err(e) => (proto.clone_ref(py), Some(e)),
            }
        });
        let mut ctl = PyController::new(obj, hand, cfg.clone(), mu);
        if let Some(e) = err {
            ctl.error_text = Some(format!("making the trial's controller: {e}"));
            ctl.error = Some(e);
        }
        Box::new(ctl)
    };
    ControllerChoice::custom(name, std::sync::Arc::new(build)).map_err(|e| bad(e.to_string()))
}

/// Runs a Monte Carlo study (as `tactile-grasp montecarlo`) into `out` (default: a
/// fresh temporary folder) and returns (summary.json text, trials.jsonl text, the folder).
/// `controllers` mixes built-in names and Python controllers ([`study_controller`]).
#[pyfunction]
#[pyo3(signature = (path, trials=None, seed=None, jobs=None, controllers=None, out=None))]
fn montecarlo(
    py: Python<'_>,
    path: PathBuf,
    trials: Option<u64>,
    seed: Option<u64>,
    jobs: Option<usize>,
    controllers: Option<Vec<Bound<'_, PyAny>>>,
    out: Option<PathBuf>,
) -> PyResult<(String, String, String)> {
    use tactile_grasp::montecarlo::{Progress, RunOptions, Study};
    let controllers = controllers
        .map(|v| {
            v.iter()
                .enumerate()
                .map(|(i, c)| study_controller(py, i, c))
                .collect::<PyResult<Vec<_>>>()
        })
        .transpose()?;
    py.detach(|| {
        let study = Study::load(&path).map_err(|e| StudyError::new_err(e.to_string()))?;
        let mc = &study.sampler.spec;
        let controllers =
            controllers.unwrap_or_else(|| mc.controllers.iter().map(|&k| k.into()).collect());
        tactile_grasp::validate::distinct(&controllers, "controllers")
            .map_err(|e| StudyError::new_err(format!("controllers: {}", e.message)))?;
        if trials == Some(0) {
            return Err(StudyError::new_err("trials: expected at least 1"));
        }
        if jobs == Some(0) {
            return Err(StudyError::new_err("jobs: expected at least 1"));
        }
        let out = match out {
            Some(o) => o,
            None => unique_temp_dir()?,
        };
        let opts = RunOptions {
            trials: trials.unwrap_or(mc.trials as u64),
            seed: seed.unwrap_or(mc.seed),
            jobs: jobs
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
            controllers,
            out: out.clone(),
            resume: false,
            shard: None,
            progress: Progress::Quiet,
        };
        let stop = std::sync::atomic::AtomicBool::new(false);
        tactile_grasp::montecarlo::run(&study, &opts, &stop)
            .map_err(|e| StudyError::new_err(e.to_string()))?;
        let read = |f: &str| {
            std::fs::read_to_string(out.join(f))
                .map_err(|e| RunError::new_err(format!("{}: {e}", out.join(f).display())))
        };
        Ok((
            read("summary.json")?,
            read("trials.jsonl")?,
            out.display().to_string(),
        ))
    })
}

fn unique_temp_dir() -> PyResult<PathBuf> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    let d = std::env::temp_dir().join(format!(
        "tactile-grasp-mc-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::SeqCst)
    ));
    if d.exists() {
        std::fs::remove_dir_all(&d).map_err(|e| RunError::new_err(e.to_string()))?;
    }
    Ok(d)
}

#[pymodule]
fn _tactile_grasp(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // A diverging world's caught engine panic is reported as the outcome, not printed.
    tactile_grasp::probe::quiet_caught_panics();
    m.add_function(wrap_pyfunction!(load_hand, m)?)?;
    m.add_function(wrap_pyfunction!(validate, m)?)?;
    m.add_function(wrap_pyfunction!(run_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(montecarlo, m)?)?;
    m.add_class::<EnvCore>()?;
    let py = m.py();
    m.add("TactileGraspError", py.get_type::<TactileGraspError>())?;
    m.add("HandError", py.get_type::<HandError>())?;
    m.add("ScenarioError", py.get_type::<ScenarioError>())?;
    m.add("StudyError", py.get_type::<StudyError>())?;
    m.add("RunError", py.get_type::<RunError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
