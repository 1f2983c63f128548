//! The built-in scenarios: the three held-object setups the `hold` and `compare` commands,
//! the benches and the tests use, as scenarios (so that every trial goes through one path:
//! a scenario, compiled to a trial, run by the runner).

use super::{Scenario, ScenarioError};
use crate::model::HandModel;
use crate::refine::ControllerKind;
use std::path::{Path, PathBuf};

/// A built-in setup: a hand, an object on the table between its open fingers, and the
/// grasp pose that pinches it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
#[value(rename_all = "kebab-case")]
pub enum Builtin {
    /// The four-finger hand pinching a 5 cm, 100 g cube.
    FourFingerCube,
    /// The three-finger hand pinching a 6 cm, 80 g sphere.
    ThreeFingerSphere,
    /// The Allegro right hand (assets/hands/allegro) pinching a 6 cm, 50 g sphere (another
    /// Allegro hand.toml with a `pinch_sphere60` pose may be given with --hand).
    AllegroSphere,
}

/// What a built-in scenario runs: its main phase and what happens in it.
#[derive(Clone, Debug, PartialEq)]
pub struct BuiltinRun {
    /// The controller (default open loop).
    pub controller: ControllerKind,
    /// Main-phase duration, s (default 2).
    pub duration: f64,
    /// Mass added to the object at 0.2 s, kg (default none).
    pub payload: Option<f64>,
    /// Object mass, kg (default: the setup's).
    pub mass: Option<f64>,
    /// Object friction coefficient (default [`crate::sim::DEFAULT_FRICTION`]).
    pub friction: Option<f64>,
    /// Time step, s (default 0.001).
    pub dt: Option<f64>,
    /// Solver iterations (default: the world's).
    pub solver_iterations: Option<usize>,
    /// Inner PGS iterations (default: the world's).
    pub pgs_iterations: Option<usize>,
    /// Friction in the position-correction pass (default false).
    pub friction_in_bias_pass: bool,
}

impl Default for BuiltinRun {
    fn default() -> Self {
        BuiltinRun {
            controller: ControllerKind::OpenLoop,
            duration: 2.0,
            payload: None,
            mass: None,
            friction: None,
            dt: None,
            solver_iterations: None,
            pgs_iterations: None,
            friction_in_bias_pass: false,
        }
    }
}

impl Builtin {
    /// The setup's own hand, relative to the repository root.
    pub fn hand_file(self) -> PathBuf {
        PathBuf::from(match self {
            Builtin::FourFingerCube => "assets/hands/four_finger/hand.toml",
            Builtin::ThreeFingerSphere => "assets/hands/three_finger/hand.toml",
            Builtin::AllegroSphere => "assets/hands/allegro/hand.toml",
        })
    }

    /// The grasp pose the setup needs in the hand.
    pub fn pose(self) -> &'static str {
        match self {
            Builtin::FourFingerCube => "pinch_cube50",
            _ => "pinch_sphere60",
        }
    }

    /// The kebab-case name.
    pub fn name(self) -> &'static str {
        match self {
            Builtin::FourFingerCube => "four-finger-cube",
            Builtin::ThreeFingerSphere => "three-finger-sphere",
            Builtin::AllegroSphere => "allegro-sphere",
        }
    }

    /// The scenario's text (TOML; every number printed exactly), for `hand_file` loaded
    /// as `hand`.
    pub fn text(self, hand_file: &Path, hand: &HandModel, run: &BuiltinRun) -> String {
        let pi = std::f64::consts::PI;
        let (palm_xyz, palm_rpy, shape, mass, object_xyz, squeeze) = match self {
            Builtin::FourFingerCube => (
                [0.0, 0.0, 0.155],
                [pi, 0.0, 0.0],
                "{ type = \"box\", size = [0.05, 0.05, 0.05] }".to_string(),
                0.1,
                [0.0, 0.0, 0.025],
                String::new(),
            ),
            Builtin::ThreeFingerSphere => (
                [0.0, 0.0, 0.135],
                [pi, 0.0, 0.0],
                "{ type = \"sphere\", radius = 0.03 }".to_string(),
                0.08,
                [0.0, 0.0, 0.03],
                String::new(),
            ),
            Builtin::AllegroSphere => {
                // Palm facing down (hand x down); the sphere centre in the palm frame at
                // first contact is from the search that found the pose; thumb, index and
                // middle squeeze 20 mm along their normals.
                let rot = nalgebra::Vector3::new(0.0, std::f64::consts::FRAC_PI_2, 0.0);
                let c_hand = nalgebra::Vector3::new(0.1162, 0.0440, -0.0240);
                let r = 0.03;
                let c_rel =
                    nalgebra::Isometry3::new(nalgebra::Vector3::zeros(), rot).rotation * c_hand;
                let palm = nalgebra::Vector3::new(0.0, 0.0, r - c_rel.z);
                let pads: Vec<String> = [0, 1, 3]
                    .iter()
                    .filter_map(|&i| hand.pads.get(i))
                    .map(|p| format!("{:?}", p.name))
                    .collect();
                (
                    [palm.x, palm.y, palm.z],
                    [0.0, rot.y, 0.0],
                    format!("{{ type = \"sphere\", radius = {r:?} }}"),
                    0.05,
                    [palm.x + c_rel.x, palm.y + c_rel.y, r],
                    format!("squeeze = 0.02\nsqueeze_pads = [{}]\n", pads.join(", ")),
                )
            }
        };
        let v3 = |v: [f64; 3]| format!("[{:?}, {:?}, {:?}]", v[0], v[1], v[2]);
        let mut world = String::new();
        if let Some(dt) = run.dt {
            world.push_str(&format!("dt = {dt:?}\n"));
        }
        if let Some(n) = run.solver_iterations {
            world.push_str(&format!("solver_iterations = {n}\n"));
        }
        if let Some(n) = run.pgs_iterations {
            world.push_str(&format!("pgs_iterations = {n}\n"));
        }
        if run.friction_in_bias_pass {
            world.push_str("friction_in_bias_pass = true\n");
        }
        let payload = run.payload.map_or(String::new(), |m| {
            format!("[[perturbations]]\ntype = \"payload\"\ntime = 0.2\nmass = {m:?}\n")
        });
        format!(
            "description = \"built-in setup {name}\"\nduration = {duration:?}\n\n\
             [world]\n{world}\n\
             [hand]\nfile = {file:?}\npalm = {{ xyz = {palm}, rpy = {rpy} }}\n\n\
             [object]\nshape = {shape}\nmass = {mass:?}\nfriction = {friction:?}\npose = {{ xyz = {obj} }}\n\n\
             [grasp]\npose = {pose:?}\n{squeeze}\n\
             [controller]\nname = \"{controller}\"\n\n{payload}",
            name = self.name(),
            duration = run.duration,
            file = hand_file.display().to_string(),
            palm = v3(palm_xyz),
            rpy = v3(palm_rpy),
            mass = run.mass.unwrap_or(mass),
            friction = run.friction.unwrap_or(crate::sim::DEFAULT_FRICTION),
            obj = v3(object_xyz),
            pose = self.pose(),
            controller = run.controller,
        )
    }

    /// The scenario, parsed and validated as if read from `builtin/<name>.toml` in the
    /// current directory (the hand file resolves against the current directory).
    pub fn scenario(
        self,
        hand_file: &Path,
        hand: &HandModel,
        run: &BuiltinRun,
    ) -> Result<Scenario, ScenarioError> {
        let path = PathBuf::from(format!("{}.toml", self.name()));
        super::parse(&self.text(hand_file, hand, run), &path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_parses_validates_and_pinches_with_its_named_pose() {
        for b in [
            Builtin::FourFingerCube,
            Builtin::ThreeFingerSphere,
            Builtin::AllegroSphere,
        ] {
            let root = Path::new(env!("CARGO_MANIFEST_DIR"));
            let file = root.join(b.hand_file());
            let hand = HandModel::load(&file).unwrap();
            let sc = b.scenario(&file, &hand, &BuiltinRun::default()).unwrap();
            assert_eq!(sc.grasp.pose.as_deref(), Some(b.pose()));
            assert_eq!(sc.controller.name, ControllerKind::OpenLoop);
            let setup = sc.setup(&hand).unwrap();
            assert_eq!(setup.grasp.len(), hand.num_joints());
        }
    }
}
