//! A validated scenario compiled to what the runner takes: the objects, the grasp setup
//! and the trial settings.

use super::{ObjectSpecToml, PlanSource, PoseSpec, Scenario, ShapeSpec, SqueezeForceSpec};
use crate::estimate::EstimatorConfig;
use crate::grasp::{GraspSetup, HoldTest};
use crate::model::HandModel;
use crate::runner::TrialConfig;
use crate::sim::{HandPlacement, ObjectShape, ObjectSpec};
use crate::timeline::Timeline;
use crate::validate::FieldError;
use nalgebra::Vector3;

impl Scenario {
    /// The object as the simulator takes it.
    pub fn object(&self) -> Result<ObjectSpec, FieldError> {
        to_object(&self.object).map_err(|e| e.under("object"))
    }

    /// The object as the grasp was planned for: its nominal pose (no `pose_error`) and
    /// size (`scale` 1).
    pub fn planned_object(&self) -> Result<ObjectSpec, FieldError> {
        let mut nominal = self.object.clone();
        nominal.pose_error = PoseSpec::default();
        nominal.scale = 1.0;
        to_object(&nominal).map_err(|e| e.under("object"))
    }
}

/// An `[object]` table as the simulator takes it (meshes are loaded here; a mesh that
/// cannot be read is an error at `shape.file`).
pub fn to_object(o: &ObjectSpecToml) -> Result<ObjectSpec, FieldError> {
    {
        let k = o.scale;
        let shape = match &o.shape {
            ShapeSpec::Box { size } => ObjectShape::Box {
                half_extents: Vector3::from(*size) * 0.5 * k,
            },
            ShapeSpec::Sphere { radius } => ObjectShape::Sphere { radius: radius * k },
            ShapeSpec::Cylinder { radius, height } => ObjectShape::Cylinder {
                radius: radius * k,
                half_height: height / 2.0 * k,
            },
            ShapeSpec::Capsule { radius, height } => ObjectShape::Capsule {
                radius: radius * k,
                half_height: height / 2.0 * k,
            },
            ShapeSpec::Mesh {
                file,
                scale,
                convex,
            } => {
                let sc = Vector3::from(*scale) * k;
                let bad = |e: crate::model::MeshError| {
                    FieldError::new("shape.file", format!("{}: {e}", file.display()))
                };
                if *convex {
                    ObjectShape::ConvexMesh {
                        points: crate::model::load_convex_mesh(file, sc).map_err(bad)?,
                    }
                } else {
                    let (vertices, triangles) =
                        crate::model::load_trimesh(file, sc).map_err(bad)?;
                    ObjectShape::TriMesh {
                        vertices,
                        triangles,
                    }
                }
            }
        };
        Ok(ObjectSpec {
            shape,
            mass: o.mass,
            friction: o.friction,
            restitution: o.restitution,
            pose: o.pose.isometry() * o.pose_error.isometry(),
        })
    }
}

impl Scenario {
    /// The settings of `[grasp] search` against `hand` (pad names resolved), `None` when
    /// the scenario names its grasp otherwise.
    pub fn search_config(
        &self,
        hand: &HandModel,
    ) -> Result<Option<crate::search::SearchConfig>, FieldError> {
        let Some(s) = &self.grasp.search else {
            return Ok(None);
        };
        if s.pads.is_empty() {
            return Err(FieldError::at(
                &["grasp", "search", "pads"],
                "expected at least one pad name",
            ));
        }
        if !(1..=10_000).contains(&s.starts) {
            return Err(FieldError::at(
                &["grasp", "search", "starts"],
                format!(
                    "expected 1..=10000 starting configurations, got {}",
                    s.starts
                ),
            ));
        }
        let pads = s
            .pads
            .iter()
            .map(|n| {
                hand.pad_index(n)
                    .map_err(|m| FieldError::at(&["grasp", "search", "pads"], m))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut distinct = pads.clone();
        distinct.sort_unstable();
        distinct.dedup();
        if distinct.len() != pads.len() {
            return Err(FieldError::at(
                &["grasp", "search", "pads"],
                "expected each pad once",
            ));
        }
        Ok(Some(crate::search::SearchConfig {
            pads,
            starts: s.starts,
            seed: s.seed,
            ..Default::default()
        }))
    }

    /// The joint values `[grasp] search` finds for `hand` (see [`crate::search`]): the
    /// `rank`-th grasp of the object at its nominal pose, in the palm frame.
    pub fn searched_grasp(
        &self,
        hand: &HandModel,
    ) -> Result<Option<nalgebra::DVector<f64>>, FieldError> {
        let Some(cfg) = self.search_config(hand)? else {
            return Ok(None);
        };
        let rank = self.grasp.search.as_ref().map_or(0, |s| s.rank);
        let planned = self.planned_object()?;
        let in_palm = self.hand.palm.isometry().inverse() * planned.pose;
        // The table (z = 0) is there while the hand closes.
        let cfg = crate::search::SearchConfig {
            table: Some(crate::search::Table {
                up: planned.pose.rotation.inverse() * Vector3::z(),
                height: planned.pose.translation.z,
            }),
            ..cfg
        };
        let report = crate::search::search(hand, &planned.shape, &in_palm, &cfg)
            .map_err(|e| FieldError::at(&["grasp", "search"], e.to_string()))?;
        match report.candidates.get(rank) {
            Some(c) => Ok(Some(c.q.clone())),
            None => Err(FieldError::at(
                &["grasp", "search"],
                format!(
                    "found {} grasp(s), no grasp of rank {rank}: of {} starts {} reached the object's surface with the pads' normals opposed and {} of those entered the object or the table; move the object or the palm, or add starts",
                    report.candidates.len(),
                    report.starts,
                    report.converged,
                    report.penetrating
                ),
            )),
        }
    }

    /// The grasp setup: placement, object and grasp targets.
    pub fn setup(&self, hand: &HandModel) -> Result<GraspSetup, FieldError> {
        let mut q = hand.poses["open"].clone();
        if let Some(found) = self.searched_grasp(hand)? {
            q = found;
        }
        if let Some(p) = &self.grasp.pose {
            q = hand
                .poses
                .get(p)
                .ok_or_else(|| FieldError::at(&["grasp", "pose"], format!("no pose '{p}'")))?
                .clone();
        }
        if let Some(j) = &self.grasp.joints {
            for (k, v) in j {
                let i = hand.joint_index(k).ok_or_else(|| {
                    FieldError::at(&["grasp", "joints", k], format!("no joint '{k}'"))
                })?;
                q[i] = hand.joints[i].clamp(*v);
            }
        }
        let pads: Vec<usize> = match &self.grasp.squeeze_pads {
            None => (0..hand.pads.len()).collect(),
            Some(names) => names
                .iter()
                .map(|n| {
                    hand.pads.iter().position(|p| &p.name == n).ok_or_else(|| {
                        FieldError::at(&["grasp", "squeeze_pads"], format!("no pad '{n}'"))
                    })
                })
                .collect::<Result<_, _>>()?,
        };
        let close_until_contact = match &self.grasp.close_toward {
            Some(name) => Some(crate::grasp::CloseUntilContact {
                toward: hand
                    .poses
                    .get(name)
                    .ok_or_else(|| {
                        FieldError::at(&["grasp", "close_toward"], format!("no pose '{name}'"))
                    })?
                    .clone(),
                squeeze: self.grasp.squeeze,
                pads: pads.clone(),
            }),
            None => None,
        };
        if self.grasp.squeeze > 0.0 && close_until_contact.is_none() {
            q = crate::grasp::squeeze_targets(hand, &q, &pads, self.grasp.squeeze);
        }
        Ok(GraspSetup {
            placement: HandPlacement {
                pose: self.hand.palm.isometry(),
                driven: self.perturbations.iter().any(|p| p.is_wrist()),
                ..Default::default()
            },
            object: self.object()?,
            grasp: q,
            close_until_contact,
            planned_object: Some(self.planned_object()?),
            plan_from_model: self.grasp.plan == PlanSource::Model,
            squeeze_force: match &self.grasp.squeeze_force {
                None => None,
                Some(SqueezeForceSpec::All(f)) => Some(crate::grasp::SqueezeForce {
                    targets: pads.iter().map(|p| (*p, *f)).collect(),
                }),
                Some(SqueezeForceSpec::PerPad(m)) => Some(crate::grasp::SqueezeForce {
                    targets: m
                        .iter()
                        .map(|(n, f)| {
                            hand.pads
                                .iter()
                                .position(|p| &p.name == n)
                                .map(|p| (p, *f))
                                .ok_or_else(|| {
                                    FieldError::at(
                                        &["grasp", "squeeze_force", n],
                                        format!("no pad '{n}'"),
                                    )
                                })
                        })
                        .collect::<Result<_, _>>()?,
                }),
            },
        })
    }

    /// The trial settings; errors when a mesh cannot be read or the timeline names a pad
    /// `hand` does not have (a scenario that was not checked against its hand).
    pub fn trial(&self, hand: &HandModel) -> Result<TrialConfig, FieldError> {
        Timeline::new(&self.perturbations, hand)?;
        let extra_objects = self
            .extra_objects
            .iter()
            .enumerate()
            .map(|(i, o)| to_object(o).map_err(|e| e.under(&format!("extra_objects.{i}"))))
            .collect::<Result<Vec<_>, _>>()?;
        let mut estimator = EstimatorConfig {
            mu: self.controller.prior_mu(),
            ..Default::default()
        };
        // The robot knows its sensor's noise from the datasheet: pressures below 3 σ are
        // not contact (otherwise rectified noise over every taxel reads as force).
        let sensor = self.sensor_model()?;
        estimator.pressure_threshold = 3.0 * sensor.noise_std;
        Ok(TrialConfig {
            world: self.world.config(),
            sensor,
            estimator,
            slip_detector: Default::default(),
            seed: self.seed,
            closing: HoldTest {
                close_time: self.grasp.close_time,
                squeeze_time: self.grasp.squeeze_time,
                settle_time: self.grasp.settle_time,
                hold_time: 0.0,
            },
            duration: self.duration,
            perturbations: self.perturbations.clone(),
            outcome: Default::default(),
            record: crate::runner::Recording::SCENARIO,
            extra_objects,
        })
    }
}
