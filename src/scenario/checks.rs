//! Validation of a scenario: every value against its plausible range
//! ([`crate::validate::limits`]), then the names it uses against the loaded hand.

use super::{ObjectSpecToml, Scenario, ScenarioError, ShapeSpec, locate};
use crate::model::HandModel;
use crate::timeline::Timeline;
use crate::validate::FieldError;
use nalgebra::Vector3;
use std::path::Path;

impl ObjectSpecToml {
    /// Checks every value against its plausible range; keys relative to the table.
    pub fn validate(&self) -> Result<(), FieldError> {
        use crate::validate::{bounded3, limits, positive_up_to, unit_interval, within};
        positive_up_to(self.mass, limits::MASS, "mass", "a mass", "kg")?;
        within(
            self.friction,
            0.0,
            limits::FRICTION,
            "friction",
            "a friction coefficient",
            "",
        )?;
        unit_interval(self.restitution, "restitution")?;
        let len = |v: f64, k: &str| positive_up_to(v, limits::LENGTH, k, "a length", "m");
        match &self.shape {
            ShapeSpec::Box { size } => {
                for v in size {
                    len(*v, "shape.size")?;
                }
            }
            ShapeSpec::Sphere { radius } => len(*radius, "shape.radius")?,
            ShapeSpec::Cylinder { radius, height } | ShapeSpec::Capsule { radius, height } => {
                len(*radius, "shape.radius")?;
                len(*height, "shape.height")?;
            }
            ShapeSpec::Mesh { scale, .. } => {
                for v in scale {
                    positive_up_to(*v, 1000.0, "shape.scale", "a mesh scale", "")?;
                }
            }
        }
        positive_up_to(self.scale, 10.0, "scale", "a scale", "")?;
        let angle = 2.0 * std::f64::consts::PI;
        bounded3(
            &self.pose.xyz,
            limits::LENGTH,
            "pose.xyz",
            "a position",
            "m",
        )?;
        bounded3(&self.pose.rpy, angle, "pose.rpy", "angles", "rad")?;
        bounded3(
            &self.pose_error.xyz,
            limits::LENGTH,
            "pose_error.xyz",
            "a position",
            "m",
        )?;
        bounded3(
            &self.pose_error.rpy,
            angle,
            "pose_error.rpy",
            "angles",
            "rad",
        )?;
        Ok(())
    }
}

impl Scenario {
    /// Checks every value against its plausible range (see [`crate::validate::limits`]);
    /// the error names the key path. Names the hand must know are checked by
    /// `check_against_hand`.
    pub fn validate(&self) -> Result<(), FieldError> {
        use crate::validate::{
            bounded3, count_within, limits, non_negative, positive_up_to, unit_interval, within,
        };
        let err = |keys: &[&str], msg: String| Err(FieldError::at(keys, msg));
        positive_up_to(self.duration, limits::DURATION, "duration", "a time", "s")?;
        let w = &self.world;
        within(
            w.dt,
            limits::DT.0,
            limits::DT.1,
            "world.dt",
            "a time step",
            "s",
        )?;
        bounded3(
            &w.gravity,
            limits::GRAVITY,
            "world.gravity",
            "gravity",
            "m/s²",
        )?;
        count_within(
            w.solver_iterations,
            1,
            limits::ITERATIONS,
            "world.solver_iterations",
        )?;
        count_within(
            w.pgs_iterations,
            1,
            limits::ITERATIONS,
            "world.pgs_iterations",
        )?;
        within(
            w.prediction_distance,
            limits::PREDICTION_DISTANCE.0,
            limits::PREDICTION_DISTANCE.1,
            "world.prediction_distance",
            "a distance",
            "m",
        )?;
        within(
            w.mass_matrix_tolerance,
            0.0,
            limits::MASS_MATRIX_TOLERANCE,
            "world.mass_matrix_tolerance",
            "a tolerance",
            "",
        )?;
        within(
            w.hand_friction,
            0.0,
            limits::FRICTION,
            "world.hand_friction",
            "a friction coefficient",
            "",
        )?;
        let p = &self.hand.palm;
        bounded3(&p.xyz, limits::LENGTH, "hand.palm.xyz", "a position", "m")?;
        bounded3(
            &p.rpy,
            2.0 * std::f64::consts::PI,
            "hand.palm.rpy",
            "angles",
            "rad",
        )?;
        self.object.validate().map_err(|e| e.under("object"))?;
        for (i, x) in self.extra_objects.iter().enumerate() {
            x.validate()
                .map_err(|e| e.under(&format!("extra_objects.{i}")))?;
        }
        for (k, v) in [("rows", self.sensor.rows), ("cols", self.sensor.cols)] {
            if let Some(v) = v {
                count_within(v, 1, 64, &format!("sensor.{k}"))?;
            }
        }
        let g = &self.grasp;
        let given = [
            g.pose.is_some(),
            g.joints.is_some(),
            g.close_toward.is_some(),
            g.search.is_some(),
        ]
        .iter()
        .filter(|b| **b)
        .count();
        if given != 1 {
            return err(
                &["grasp"],
                "expected exactly one of `pose` (a named pose), `joints`, `close_toward` (close until contact) or `search` (a grasp search)".into(),
            );
        }
        if let Some(j) = &g.joints {
            for (k, v) in j {
                if !v.is_finite() {
                    return err(
                        &["grasp", "joints", k],
                        format!("expected a finite joint value, got {v}"),
                    );
                }
            }
        }
        within(g.squeeze, 0.0, 0.05, "grasp.squeeze", "a distance", "m")?;
        if let Some(sf) = &g.squeeze_force {
            match sf {
                super::SqueezeForceSpec::All(f) => {
                    positive_up_to(*f, 50.0, "grasp.squeeze_force", "a normal force", "N")?
                }
                super::SqueezeForceSpec::PerPad(m) => {
                    for (n, f) in m {
                        positive_up_to(
                            *f,
                            50.0,
                            &format!("grasp.squeeze_force.{n}"),
                            "a normal force",
                            "N",
                        )?;
                    }
                }
            }
            if g.squeeze > 0.0 {
                return err(
                    &["grasp", "squeeze_force"],
                    "give either `squeeze` (a distance) or `squeeze_force` (a force), not both"
                        .into(),
                );
            }
        }
        for (k, v) in [
            ("close_time", g.close_time),
            ("squeeze_time", g.squeeze_time),
            ("settle_time", g.settle_time),
        ] {
            within(v, 0.0, 60.0, &format!("grasp.{k}"), "a time", "s")?;
        }
        // The budget of physics substeps: a trial that validates also finishes.
        let steps = (g.close_time + g.squeeze_time + g.settle_time + self.duration) / w.dt
            * w.solver_iterations as f64;
        if steps > limits::STEPS {
            return err(
                &["world", "dt"],
                format!(
                    "{steps:.3e} physics substeps (closing phase and duration {} s at dt = {} s x {} solver iterations) exceed the budget of {:.0e} per trial",
                    self.duration,
                    w.dt,
                    w.solver_iterations,
                    limits::STEPS
                ),
            );
        }
        self.sensor_model()?
            .validate()
            .map_err(|e| e.under("sensor"))?;
        let c = &self.controller;
        self.controller_config()?
            .validate()
            .map_err(|e| e.under("controller"))?;
        if let Some(mu) = c.mu {
            positive_up_to(
                mu,
                limits::FRICTION,
                "controller.mu",
                "a friction belief",
                "",
            )?;
        }
        for (i, p) in self.perturbations.iter().enumerate() {
            p.validate(self.duration, self.object.mass)
                .map_err(|e| e.under(&format!("perturbations.{i}")))?;
        }
        let e = &self.expect;
        if let Some(m) = e.min_margin_after
            && !(m.time.is_finite()
                && m.time >= 0.0
                && m.time < self.duration
                && m.margin.is_finite())
        {
            return err(
                &["expect", "min_margin_after"],
                format!(
                    "expected a time in [0, duration = {}) s and a finite margin",
                    self.duration
                ),
            );
        }
        if let Some(v) = e.converged_within {
            non_negative(v, "expect.converged_within")?;
        }
        if let Some(sd) = e.slip_detection {
            for (k, v) in [("precision", sd.precision), ("recall", sd.recall)] {
                if let Some(v) = v {
                    unit_interval(v, &format!("expect.slip_detection.{k}"))?;
                }
            }
            if let Some(v) = sd.median_delay
                && !v.is_finite()
            {
                return err(
                    &["expect", "slip_detection", "median_delay"],
                    format!("expected a finite time in s, got {v}"),
                );
            }
        }
        for (k, v) in [
            ("max_slip", e.max_slip),
            ("max_contact_slip", e.max_contact_slip),
            ("margin_recovered_within", e.margin_recovered_within),
        ] {
            if let Some(v) = v {
                non_negative(v, &format!("expect.{k}"))?;
            }
        }
        Ok(())
    }

    /// Checks the names the scenario uses against the loaded hand.
    pub(super) fn check_against_hand(
        &self,
        hand: &HandModel,
        text: &str,
        path: &Path,
    ) -> Result<(), ScenarioError> {
        let err = |keys: &[&str], msg: String| {
            let (line, col) = locate(text, keys);
            Err(ScenarioError::At {
                path: path.to_path_buf(),
                line,
                col,
                msg: format!("{}: {msg}", keys.join(".")),
            })
        };
        for (key, pose) in [
            ("close_toward", &self.grasp.close_toward),
            ("pose", &self.grasp.pose),
        ] {
            if let Some(p) = pose
                && !hand.poses.contains_key(p)
            {
                let names: Vec<&str> = hand.poses.keys().map(|s| s.as_str()).collect();
                return err(
                    &["grasp", key],
                    format!(
                        "no pose '{p}' in {} (has: {})",
                        self.hand.file.display(),
                        names.join(", ")
                    ),
                );
            }
        }
        let located = |e: FieldError| {
            let (line, col) = locate(text, &e.keys());
            Err(ScenarioError::Field {
                path: path.to_path_buf(),
                line,
                col,
                source: e,
            })
        };
        // A search that finds nothing is a located error here, not a failed trial.
        if let Err(e) = self.searched_grasp(hand) {
            return located(e);
        }
        if let Some(super::SqueezeForceSpec::PerPad(m)) = &self.grasp.squeeze_force {
            for n in m.keys() {
                if !hand.pads.iter().any(|p| &p.name == n) {
                    let names: Vec<&str> = hand.pads.iter().map(|p| p.name.as_str()).collect();
                    return err(
                        &["grasp", "squeeze_force", n],
                        format!(
                            "no pad '{n}' on this hand (expected one of: {})",
                            names.join(", ")
                        ),
                    );
                }
            }
        }
        // Pad names are resolved here, once, by the compiler the runner uses.
        if let Err(e) = Timeline::new(&self.perturbations, hand) {
            return located(e);
        }
        if let Some(j) = &self.grasp.joints {
            for (k, v) in j {
                let Some(i) = hand.joint_index(k) else {
                    return err(
                        &["grasp", "joints", k],
                        format!("no actuated joint '{k}' in the hand"),
                    );
                };
                // As in a hand.toml pose: a value beyond the limits is an error, not clamped.
                let joint = &hand.joints[i];
                if *v < joint.lower - 1e-9 || *v > joint.upper + 1e-9 {
                    return err(
                        &["grasp", "joints", k],
                        format!(
                            "{v} is outside the joint limits [{}, {}]",
                            joint.lower, joint.upper
                        ),
                    );
                }
            }
        }
        if let ShapeSpec::Mesh {
            file,
            scale,
            convex,
        } = &self.object.shape
        {
            let r = if *convex {
                crate::model::load_convex_mesh(file, Vector3::from(*scale)).map(|_| ())
            } else {
                crate::model::load_trimesh(file, Vector3::from(*scale)).map(|_| ())
            };
            if let Err(e) = r {
                return err(
                    &["object", "shape", "file"],
                    format!("{}: {e}", file.display()),
                );
            }
        }
        Ok(())
    }
}
