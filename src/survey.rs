//! What `tactile-grasp hand survey DIR` does with every URDF under a folder: propose a
//! hand.toml for it ([`crate::model::init`]), keep one pad, load it, and hold it at its
//! `open` pose for a short simulation, classifying what happened. The measure of how many
//! real robot descriptions load and run, with no panic and no silent divergence.

use crate::model::{HandDescription, HandModel};
use crate::sim::{HandPlacement, StepStatus, World, WorldConfig};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What happened to one URDF.
#[derive(Clone, Debug, PartialEq)]
pub enum SurveyOutcome {
    /// Loaded with one proposed pad (or none, for a URDF without a fingertip), and the
    /// simulation ran without diverging.
    Ran {
        /// Actuated joints.
        joints: usize,
        /// Pads kept (0 or 1).
        pads: usize,
    },
    /// The simulation diverged and the world reported it (a detected divergence).
    Diverged {
        /// Actuated joints.
        joints: usize,
    },
    /// The simulation went non-finite or far away without the world reporting it.
    SilentDivergence {
        /// What was seen.
        detail: String,
    },
    /// The file is broken as shipped: a mesh it names is not in the folder, it is an
    /// unexpanded xacro template, a joint or mimic names a link or joint it lacks, two links share a
    /// name, or it has no link.
    Broken {
        /// The loader's one-line error.
        error: String,
    },
    /// The loader refused a file that is not broken.
    Refused {
        /// The loader's one-line error.
        error: String,
    },
    /// Something panicked (a defect, always).
    Panicked {
        /// The panic message.
        message: String,
    },
}

impl SurveyOutcome {
    /// A short name: `ran`, `diverged`, `silent`, `broken`, `refused`, `panicked`.
    pub fn name(&self) -> &'static str {
        match self {
            SurveyOutcome::Ran { .. } => "ran",
            SurveyOutcome::Diverged { .. } => "diverged",
            SurveyOutcome::SilentDivergence { .. } => "silent",
            SurveyOutcome::Broken { .. } => "broken",
            SurveyOutcome::Refused { .. } => "refused",
            SurveyOutcome::Panicked { .. } => "panicked",
        }
    }
}

/// Every `.urdf` file (any case) under `dir`, sorted.
pub fn urdfs(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p
                .extension()
                .is_some_and(|x| x.eq_ignore_ascii_case("urdf"))
            {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// Surveys one URDF: propose, keep the first pad, load, hold `seconds` of simulated time.
pub fn survey(urdf: &Path, seconds: f64) -> SurveyOutcome {
    let run =
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| survey_inner(urdf, seconds)));
    match run {
        Ok(o) => o,
        Err(p) => SurveyOutcome::Panicked {
            message: p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "(no message)".into()),
        },
    }
}

fn classify(error: String, urdf: &Path) -> SurveyOutcome {
    // The keywords are looked for after the file's own path (which may say anything).
    let text = error
        .strip_prefix(&format!("{}: ", urdf.display()))
        .unwrap_or(&error)
        .to_string();
    let broken = [
        "not found",
        "cannot read file",
        "No such file",
        "$(",
        "${",
        "does not exist",
        "expected at least one <link>",
        "duplicate link name",
        "which the URDF does not have",
    ];
    if broken.iter().any(|b| text.contains(b)) {
        SurveyOutcome::Broken { error }
    } else {
        SurveyOutcome::Refused { error }
    }
}

fn survey_inner(urdf: &Path, seconds: f64) -> SurveyOutcome {
    let packages = BTreeMap::new();
    let pads = match crate::model::init::propose(urdf, &packages) {
        Ok(p) => p.chains.into_iter().filter_map(|c| c.pad).take(1).collect(),
        Err(e) if e.to_string().contains("expected at least one actuated") => Vec::new(),
        Err(e) => return classify(e.to_string(), urdf),
    };
    let desc = HandDescription::for_urdf(urdf, packages, pads);
    let hand = match HandModel::from_description(&desc) {
        Ok(h) => h,
        Err(e) => return classify(e.to_string(), urdf),
    };
    let mut world = match World::new(&WorldConfig::default(), &hand, &HandPlacement::default()) {
        Ok(w) => w,
        Err(e) => return classify(e.to_string(), urdf),
    };
    let open = hand.poses["open"].clone();
    if let Err(e) = world.set_joint_targets(open.as_slice()) {
        return classify(e.to_string(), urdf);
    }
    let start: Vec<_> = (0..hand.bodies.len()).map(|b| world.body_pose(b)).collect();
    let steps = (seconds / world.dt()).round().max(1.0) as usize;
    for _ in 0..steps {
        if world.step() == StepStatus::Diverged {
            return SurveyOutcome::Diverged {
                joints: hand.num_joints(),
            };
        }
    }
    // Not reported, but wrong: a body non-finite, or gone more than 10 m, or spinning a
    // joint faster than 1000 rad/s.
    for (b, s) in start.iter().enumerate() {
        let p = world.body_pose(b);
        let moved = (p.translation.vector - s.translation.vector).norm();
        if !moved.is_finite() || moved > 10.0 {
            return SurveyOutcome::SilentDivergence {
                detail: format!("body {b} moved {moved} m"),
            };
        }
    }
    let qd = world.joint_velocities();
    if let Some(v) = qd.iter().find(|v| !v.is_finite() || v.abs() > 1e3) {
        return SurveyOutcome::SilentDivergence {
            detail: format!("a joint rate of {v} rad/s"),
        };
    }
    SurveyOutcome::Ran {
        joints: hand.num_joints(),
        pads: hand.pads.len(),
    }
}
