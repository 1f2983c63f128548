//! The figures behind `tactile-grasp bench`: every stage of the loop timed on the
//! committed fixtures in one run, as medians over repeated batches, with the ratios that
//! matter (closed loop against raw physics, simulated against wall time) taken within the
//! same run. Also the fixtures the criterion benches share (`benches/`).
//!
//! Wall-clock figures; nothing here is deterministic or asserted.

use crate::estimate::{EstimatorConfig, Perception};
use crate::grasp::GraspSetup;
use crate::model::HandModel;
use crate::refine::{ControllerConfig, ControllerKind};
use crate::runner::{Perturbation, Trial, TrialConfig};
use crate::sim::{GroundTruth, ObjectShape, World, WorldConfig};
use crate::tactile::{SensorModel, TactileSystem};
use crate::validate::FieldError;
use nalgebra::Point3;
use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

/// One measured figure.
#[derive(Clone, Debug)]
pub struct Figure {
    /// What was measured.
    pub name: String,
    /// Median, in `unit`.
    pub value: f64,
    /// Unit of `value`.
    pub unit: &'static str,
    /// Derived figures (rates, ratios) and remarks.
    pub note: String,
}

/// Median of a sample (sorted in place); NaN when empty.
pub fn median(xs: &mut [f64]) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    if n % 2 == 1 {
        xs[n / 2]
    } else {
        0.5 * (xs[n / 2 - 1] + xs[n / 2])
    }
}

/// Median time of one call of `f`, µs: `samples` batches of `iters` calls each.
pub fn time_us(samples: usize, iters: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..samples)
        .map(|_| {
            let s = Instant::now();
            for _ in 0..iters {
                f();
            }
            s.elapsed().as_secs_f64() * 1e6 / iters as f64
        })
        .collect();
    median(&mut t)
}

/// Every part of the sensor model switched on (gain spread, noise, drift, crosstalk,
/// 12-bit ADC, 2% dead taxels, one sample of latency, lag).
pub fn full_sensor() -> SensorModel {
    SensorModel {
        gain_std: 0.05,
        noise_std: 200.0,
        drift_std: 20.0,
        crosstalk: 0.02,
        adc_bits: Some(12),
        full_scale: 2e5,
        dead_fraction: 0.02,
        latency: 1,
        lag_tau: 0.002,
        ..Default::default()
    }
}

/// A cube of side `side` m whose faces are split into `n` × `n` squares: a closed,
/// outward-facing mesh of 12 n² triangles that is geometrically the plain cube (so the
/// grasp is the same whatever `n`).
pub fn subdivided_cube(side: f64, n: usize) -> ObjectShape {
    let n = n.max(1);
    let h = side / 2.0;
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    // Each face: an origin corner and two edge directions (u × v points outwards).
    let faces: [([f64; 3], [f64; 3], [f64; 3]); 6] = [
        ([h, -h, -h], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
        ([-h, -h, -h], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
        ([-h, h, -h], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
        ([-h, -h, -h], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        ([-h, -h, h], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([-h, -h, -h], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]),
    ];
    for (o, u, v) in faces {
        let base = vertices.len() as u32;
        for i in 0..=n {
            for j in 0..=n {
                let (a, b) = (side * i as f64 / n as f64, side * j as f64 / n as f64);
                vertices.push(Point3::new(
                    o[0] + a * u[0] + b * v[0],
                    o[1] + a * u[1] + b * v[1],
                    o[2] + a * u[2] + b * v[2],
                ));
            }
        }
        let at = |i: usize, j: usize| base + (i * (n + 1) + j) as u32;
        for i in 0..n {
            for j in 0..n {
                triangles.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
                triangles.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
            }
        }
    }
    ObjectShape::TriMesh {
        vertices,
        triangles,
    }
}

/// The held-object world of a setup (closed on the table, table removed, settled).
pub fn held(hand: &HandModel, setup: &GraspSetup) -> Result<World, crate::sim::SimError> {
    setup
        .held_world(&WorldConfig::default(), hand, 0.3)
        .map(|(w, _)| w)
}

/// Median physics step of a held world, µs.
pub fn physics_step_us(world: &mut World, samples: usize) -> f64 {
    for _ in 0..50 {
        world.step();
    }
    time_us(samples, 100, || {
        black_box(world.step());
    })
}

/// Median sensing tick (ground truth, synthesis, sensor model, estimation) of a held world
/// with `hand`'s pads, µs.
pub fn sensing_us(world: &World, hand: &HandModel, sensor: &SensorModel, samples: usize) -> f64 {
    let mut tactile = TactileSystem::new(hand, sensor, 7).expect("valid sensor");
    let mut perception = Perception::new(hand, &tactile.synth.pads, &EstimatorConfig::default());
    let mut truth = GroundTruth::default();
    let mut q = vec![0.0; hand.num_joints()];
    time_us(samples, 100, || {
        world.ground_truth_into(&mut truth);
        tactile.step(world, &truth);
        world.read_joint_positions(&mut q);
        black_box(perception.update(&q, tactile.readings())[0].f_n);
    })
}

/// The closed loop of the four-finger hand holding the cube under `controller`, with the
/// default scenario's payload step at 0.2 s: median time of one main-phase step, µs, over
/// control periods (each sample a whole number of periods, so control ticks are included
/// in proportion), measured after the payload.
pub fn closed_loop_step_us(
    hand: &HandModel,
    setup: &GraspSetup,
    controller: ControllerKind,
    sensor: &SensorModel,
    samples: usize,
) -> f64 {
    let cfg = TrialConfig {
        sensor: sensor.clone(),
        duration: 2.0,
        perturbations: vec![Perturbation::Payload {
            time: 0.2,
            mass: 0.2,
        }],
        ..Default::default()
    };
    let pitches = crate::tactile::pad_pitches(hand);
    let mut c = controller.build(hand, &pitches, &ControllerConfig::default());
    let mut trial = Trial::start(hand, setup, &cfg, c.as_mut()).expect("trial starts");
    for _ in 0..200 {
        let _ = trial.step();
    }
    // At most 1.8 s of main phase in all: the default scenario's length (the qp controller
    // lets the cube go after about 3.5 s of this payload; see the README).
    let per = (1600 / samples.max(1)).clamp(10, 100) / 10 * 10;
    time_us(samples, per, || {
        black_box(trial.step().ok());
    })
}

/// The default scenario timed end to end ([`default_scenario`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScenarioTiming {
    /// Median wall time of the whole run (closing phase and main phase), s.
    pub wall: f64,
    /// Simulated time of the whole run, s.
    pub simulated: f64,
    /// Simulated time of the main phase, s.
    pub main_phase: f64,
    /// Medians of the main phase's wall, physics, sensing and control time, s.
    pub parts: [f64; 4],
}

/// Why the default scenario could not be timed.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// The scenario does not load.
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// A run failed.
    #[error(transparent)]
    Run(#[from] crate::scenario::RunError),
    /// The scenario does not compile to a trial.
    #[error("{0}")]
    Setup(FieldError),
    /// The simulator refused the run.
    #[error(transparent)]
    Sim(crate::sim::SimError),
}

/// Runs the default scenario `runs` times.
pub fn default_scenario(path: &Path, runs: usize) -> Result<ScenarioTiming, BenchError> {
    let sc = crate::scenario::load(path)?;
    let g = &sc.spec.grasp;
    let sim = g.close_time + g.squeeze_time + g.settle_time + sc.spec.duration;
    let mut wall = Vec::new();
    let mut parts: [Vec<f64>; 4] = Default::default();
    for _ in 0..runs {
        let t = Instant::now();
        let r = crate::scenario::execute(&sc)?;
        wall.push(t.elapsed().as_secs_f64());
        let o = &r.outcome;
        for (v, x) in
            parts
                .iter_mut()
                .zip([o.wall_time, o.physics_time, o.sense_time, o.control_time])
        {
            v.push(x);
        }
    }
    let m = parts.each_mut().map(|v| median(v));
    Ok(ScenarioTiming {
        wall: median(&mut wall),
        simulated: sim,
        main_phase: sc.spec.duration,
        parts: m,
    })
}

/// The QP benchmarks' input: the held cube's estimates after 20 more steps, with every
/// pad on the verge of slipping (shear at 98% of the friction cone), the plan recorded
/// from them, the joint angles and targets, and the pads' pitches.
#[derive(Clone, Debug)]
pub struct QpFixture {
    /// Joint angles, rad.
    pub q: Vec<f64>,
    /// Joint targets, rad.
    pub targets: Vec<f64>,
    /// Contact estimates per pad.
    pub contacts: Vec<crate::estimate::ContactEstimate>,
    /// The plan.
    pub plan: crate::refine::GraspPlan,
    /// Taxel pitch per pad, m.
    pub pitches: Vec<f64>,
}

impl QpFixture {
    /// From a held world (stepped 20 more times).
    pub fn new(hand: &HandModel, world: &mut World) -> QpFixture {
        use crate::estimate::ContactEstimate;
        let mut tactile = TactileSystem::new(hand, &SensorModel::default(), 1).expect("sensor");
        let mut perception =
            Perception::new(hand, &tactile.synth.pads, &EstimatorConfig::default());
        let mut truth = GroundTruth::default();
        let mut q = vec![0.0; hand.num_joints()];
        for _ in 0..20 {
            world.step();
            world.ground_truth_into(&mut truth);
            tactile.step(world, &truth);
            world.read_joint_positions(&mut q);
            perception.update(&q, tactile.readings());
        }
        let plan = crate::refine::GraspPlan::from_estimates(perception.estimates());
        let contacts = perception
            .estimates()
            .iter()
            .map(|e| {
                let t = e.f_t.try_normalize(1e-12).unwrap_or(nalgebra::Vector3::z());
                ContactEstimate {
                    f_t: t * 0.98 * 0.8 * e.f_n,
                    h: -0.02,
                    gamma: 0.02 * 0.8 * e.f_n,
                    ..*e
                }
            })
            .collect();
        QpFixture {
            q,
            targets: world.joint_targets().to_vec(),
            contacts,
            plan,
            pitches: crate::tactile::pad_pitches(hand),
        }
    }

    /// The control input it makes.
    pub fn input(&self) -> crate::refine::ControlInput<'_> {
        crate::refine::ControlInput {
            time: 0.0,
            q: &self.q,
            period: 0.01,
            targets: &self.targets,
            contacts: &self.contacts,
            plan: &self.plan,
            readings: &[],
        }
    }
}

/// The lesson's QP tick timed on the [`QpFixture`] ([`qp_tick_us`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QpTickTiming {
    /// Median control tick (linearise, assemble, Clarabel solve), µs.
    pub tick_us: f64,
    /// Median Clarabel solve alone on the same data, µs.
    pub solve_us: f64,
    /// What the tick did.
    pub status: crate::refine::ControlStatus,
}

/// Times the lesson's QP control tick of the four-finger hand on the [`QpFixture`].
pub fn qp_tick_us(
    hand: &HandModel,
    world: &mut World,
    balance: bool,
    samples: usize,
) -> QpTickTiming {
    use crate::refine::QpController;
    let fx = QpFixture::new(hand, world);
    let cfg = ControllerConfig {
        balance,
        ..Default::default()
    };
    let mut qp = QpController::new(hand, &fx.pitches, &cfg);
    let (us, status) = reset_tick_us(&mut qp, &fx, samples);
    // The solve alone, on the same data.
    let data = qp.last_data().clone();
    let mut solver = crate::refine::LocalQp::new(hand.num_joints(), qp.qp().chains().to_vec());
    let solve = time_us(samples, 20, || {
        black_box(solver.solve(&data).iterations);
    });
    QpTickTiming {
        tick_us: us,
        solve_us: solve,
        status,
    }
}

/// Times the default controller's tick, the force-level `qp`
/// ([`crate::refine::ForceQpController`]: FK, the grasp model, assembly and the Clarabel
/// solve), on the [`QpFixture`], each call from a reset controller so that it refines;
/// median µs and what the tick did.
pub fn force_qp_tick_us(
    hand: &HandModel,
    world: &mut World,
    samples: usize,
) -> (f64, crate::refine::ControlStatus) {
    let fx = QpFixture::new(hand, world);
    let mut qp =
        crate::refine::ForceQpController::new(hand, &fx.pitches, &ControllerConfig::default());
    reset_tick_us(&mut qp, &fx, samples)
}

/// Median µs of `ctl`'s tick on the fixture's input, and what its first tick did. Each
/// timed tick starts from a fresh decision state: on the same input twice, the decision
/// flow would otherwise hold after the first solve (and time the hold).
fn reset_tick_us(
    ctl: &mut dyn crate::refine::Controller,
    fx: &QpFixture,
    samples: usize,
) -> (f64, crate::refine::ControlStatus) {
    let input = fx.input();
    let mut delta = vec![0.0; fx.q.len()];
    let status = ctl.control(&input, &mut delta).status;
    let us = time_us(samples, 20, || {
        ctl.reset();
        black_box(ctl.control(&input, &mut delta).cost);
    });
    (us, status)
}

/// Wraps the `qp` controller and keeps a copy of every QP it solves (for replaying a real
/// trial's QPs against the solver alone).
struct QpRecorder {
    inner: crate::refine::QpController,
    data: Vec<crate::refine::QpData>,
}

impl crate::refine::Controller for QpRecorder {
    fn name(&self) -> &'static str {
        ControllerKind::QpLesson.name()
    }
    fn rate_divisor(&self) -> usize {
        self.inner.rate_divisor()
    }
    fn control(
        &mut self,
        input: &crate::refine::ControlInput,
        delta: &mut [f64],
    ) -> crate::refine::ControlOutput {
        use crate::refine::{ControlStatus, QpStatus};
        let out = self.inner.control(input, delta);
        // Solved or failed in the solver; holds and refused (non-finite) inputs are not QPs.
        match out.status {
            ControlStatus::Solved | ControlStatus::AlmostSolved => {
                self.data.push(self.inner.last_data().clone())
            }
            ControlStatus::Fallback(s) if s != QpStatus::NonFiniteInput => {
                self.data.push(self.inner.last_data().clone())
            }
            _ => {}
        }
        out
    }
    fn reset(&mut self) {
        self.inner.reset();
    }
}

/// The QPs of one run ([`scenario_qps`]).
#[derive(Clone, Debug)]
pub struct RecordedQps {
    /// Every QP, in the order solved.
    pub qps: Vec<crate::refine::QpData>,
    /// The joint chains of the hand (the solver's structure).
    pub chains: Vec<Vec<usize>>,
}

/// Every QP the lesson's QP controller (`qp-lesson`) solves in one run of the scenario at
/// `path` (its own hand, setup and controller settings), with the joint chains of its hand.
pub fn scenario_qps(path: &Path) -> Result<RecordedQps, BenchError> {
    let sc = crate::scenario::load(path)?;
    let hand = &sc.hand;
    let setup = sc.spec.setup(hand).map_err(BenchError::Setup)?;
    let trial = sc.spec.trial(hand).map_err(BenchError::Setup)?;
    let pitches = crate::tactile::pad_pitches(hand);
    let mut rec = QpRecorder {
        inner: crate::refine::QpController::new(
            hand,
            &pitches,
            &sc.spec.controller_config().map_err(BenchError::Setup)?,
        ),
        data: Vec::new(),
    };
    crate::runner::run_trial(hand, &setup, &trial, &mut rec).map_err(BenchError::Sim)?;
    let chains = rec.inner.qp().chains().to_vec();
    Ok(RecordedQps {
        qps: rec.data,
        chains,
    })
}

/// Recorded QPs replayed on the solver alone ([`qp_replay_us`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReplayTiming {
    /// Median solve time, µs.
    pub solve_us: f64,
    /// The smallest, median and largest iteration counts of the first round.
    pub iterations: [u32; 3],
}

/// Replays recorded QPs on one solver (as the controller uses it: one solver, updated in
/// place), `rounds` times.
pub fn qp_replay_us(
    qps: &[crate::refine::QpData],
    chains: &[Vec<usize>],
    rounds: usize,
) -> ReplayTiming {
    let n = qps.first().map_or(0, |d| d.g.len());
    let mut solver = crate::refine::LocalQp::new(n, chains.to_vec());
    let mut times = Vec::with_capacity(qps.len() * rounds);
    let mut iterations = Vec::with_capacity(qps.len());
    for round in 0..rounds {
        for d in qps {
            let t = Instant::now();
            let it = black_box(solver.solve(d)).iterations;
            times.push(t.elapsed().as_secs_f64() * 1e6);
            if round == 0 {
                iterations.push(it);
            }
        }
    }
    iterations.sort_unstable();
    let at = |q: usize| iterations.get(q).copied().unwrap_or(0);
    let k = iterations.len();
    ReplayTiming {
        solve_us: median(&mut times),
        iterations: [at(0), at(k / 2), at(k.saturating_sub(1))],
    }
}
