//! The timeline of a trial's main phase: the perturbations (one serde type, read from a
//! scenario's `[[perturbations]]` and run by the runner), their checks, and the compiled
//! [`Timeline`] that applies them step by step.
//!
//! Times are in the main phase (t = 0 when the plan is recorded), s; forces N, torques
//! N·m, impulses N·s, all in the world frame. Adding a kind of perturbation means a variant
//! here, its arms in [`Perturbation::span`], [`Perturbation::validate`] and
//! [`Timeline::new`] / [`Timeline::apply`], and its line in the README.

use crate::model::HandModel;
use crate::sim::{SimError, World};
use crate::tactile::TactileSystem;
use crate::validate::{FieldError, limits};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// One perturbation (`[[perturbations]]` in a scenario; `type` names the kind).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Perturbation {
    /// Adds `mass` kg to the object at `time` s.
    Payload {
        /// When, s.
        time: f64,
        /// Added mass, kg (may be negative, down to the object's mass; the total stays
        /// within (0, 1000] kg).
        mass: f64,
    },
    /// A force on the object's centre of mass during `[start, end)`: either `force` as a
    /// vector, or `magnitude` with `azimuth` (and `elevation`), which is the form to sample
    /// a direction from in a Monte Carlo study.
    Force {
        /// Start, s.
        start: f64,
        /// End, s.
        end: f64,
        /// Force, N, world frame, each component within ±10⁴ N (or give `magnitude`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        force: Option<[f64; 3]>,
        /// Size of the force, N, within ±10⁴ N (instead of `force`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        magnitude: Option<f64>,
        /// With `magnitude`: direction in the world x-y plane, rad from +x towards +y
        /// (default 0).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        azimuth: Option<f64>,
        /// With `magnitude`: angle above the x-y plane, rad (default 0).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        elevation: Option<f64>,
    },
    /// Sets the object's friction coefficient at `time`.
    Friction {
        /// When, s.
        time: f64,
        /// New coefficient, in [0, 10].
        mu: f64,
    },
    /// A torque on the object during `[start, end)`.
    Torque {
        /// Start, s.
        start: f64,
        /// End, s.
        end: f64,
        /// Torque, N·m, world frame, each component within ±1000 N·m.
        torque: [f64; 3],
    },
    /// An impulse on the object at `time`, delivered over one physics step.
    Impulse {
        /// When, s.
        time: f64,
        /// Impulse, N·s, world frame, each component within ±100 N·s.
        impulse: [f64; 3],
    },
    /// Lift the wrist by `height` m over `[start, end]` (smooth profile), then stay.
    Lift {
        /// Start, s.
        start: f64,
        /// End, s.
        end: f64,
        /// Height, m, within ±1 m.
        height: f64,
    },
    /// Shake the wrist along `axis` with `amplitude` m at `frequency` Hz during `[start, end]`.
    Shake {
        /// Start, s.
        start: f64,
        /// End, s.
        end: f64,
        /// Direction (world; normalised, not zero).
        axis: [f64; 3],
        /// Amplitude, m, in [0, 0.2].
        amplitude: f64,
        /// Frequency, Hz, in (0, 50].
        frequency: f64,
    },
    /// Turn the wrist about the palm origin by `rpy` rad over `[start, end]`, then stay.
    Rotate {
        /// Start, s.
        start: f64,
        /// End, s.
        end: f64,
        /// Roll, pitch, yaw, rad, each within ±2π.
        rpy: [f64; 3],
    },
    /// From `time` on: `dead_fraction` of a pad's taxels die and/or its noise becomes
    /// `noise_std` Pa (`pad` by name; every pad when absent).
    SensorFault {
        /// When, s.
        time: f64,
        /// Pad name (absent: every pad); a name the hand does not have is an error.
        pad: Option<String>,
        /// Fraction of taxels that die, in [0, 1] (default 0).
        #[serde(default)]
        dead_fraction: f64,
        /// New noise standard deviation, Pa, ≥ 0 (absent: unchanged).
        noise_std: Option<f64>,
        /// New latency, samples, at most 10000 (absent: unchanged).
        latency: Option<usize>,
    },
}

/// When a perturbation acts: `start == end` for an instantaneous one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Span {
    /// Start (or the instant), s.
    pub start: f64,
    /// End, s.
    pub end: f64,
    /// Whether it lasts (`start`/`end` keys) or happens at an instant (`time`).
    pub lasting: bool,
}

impl Perturbation {
    /// When it acts.
    pub fn span(&self) -> Span {
        use Perturbation::*;
        match self {
            Payload { time, .. }
            | Friction { time, .. }
            | Impulse { time, .. }
            | SensorFault { time, .. } => Span {
                start: *time,
                end: *time,
                lasting: false,
            },
            Force { start, end, .. }
            | Torque { start, end, .. }
            | Lift { start, end, .. }
            | Shake { start, end, .. }
            | Rotate { start, end, .. } => Span {
                start: *start,
                end: *end,
                lasting: true,
            },
        }
    }

    /// When it starts, s.
    pub fn start(&self) -> f64 {
        self.span().start
    }

    /// When it ends (= start for instantaneous ones), s.
    pub fn end(&self) -> f64 {
        self.span().end
    }

    /// Whether it moves the wrist (the palm must then be driven).
    pub fn is_wrist(&self) -> bool {
        matches!(
            self,
            Perturbation::Lift { .. } | Perturbation::Shake { .. } | Perturbation::Rotate { .. }
        )
    }

    /// For a force: the force vector, N (from `force`, or from `magnitude`, `azimuth`
    /// and `elevation`).
    pub fn force_vector(&self) -> Option<Vector3<f64>> {
        match self {
            Perturbation::Force { force: Some(f), .. } => Some(Vector3::from(*f)),
            Perturbation::Force {
                magnitude: Some(m),
                azimuth,
                elevation,
                ..
            } => {
                let (az, el) = (azimuth.unwrap_or(0.0), elevation.unwrap_or(0.0));
                Some(*m * Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()))
            }
            _ => None,
        }
    }

    /// Checks the values against their ranges, for a main phase of `duration` s and an
    /// object of `object_mass` kg; keys are relative to the entry (`mass`, `start`).
    pub fn validate(&self, duration: f64, object_mass: f64) -> Result<(), FieldError> {
        use crate::validate::{bounded3, non_negative, unit_interval, within};
        let err = |k: &str, m: String| Err(FieldError::new(k, m));
        let span = self.span();
        let start_key = if span.lasting { "start" } else { "time" };
        if !(span.start.is_finite() && span.start >= 0.0) || span.start >= duration {
            return err(
                start_key,
                format!(
                    "expected a time in [0, duration = {duration}) s, got {}",
                    span.start
                ),
            );
        }
        if span.lasting && (!span.end.is_finite() || span.end <= span.start) {
            return err(
                "end",
                format!(
                    "expected an end after start = {} s, got {}",
                    span.start, span.end
                ),
            );
        }
        match self {
            Perturbation::Payload { mass, .. } => {
                let total = object_mass + mass;
                if !mass.is_finite() || total <= 0.0 || total > limits::MASS {
                    return err(
                        "mass",
                        format!(
                            "the object's mass would become {total} kg (expected (0, {}] kg)",
                            limits::MASS
                        ),
                    );
                }
            }
            Perturbation::Force {
                force,
                magnitude,
                azimuth,
                elevation,
                ..
            } => match (force, magnitude) {
                (Some(_), Some(_)) => {
                    return err(
                        "magnitude",
                        "give either `force` or `magnitude` (with azimuth, elevation), not both"
                            .into(),
                    );
                }
                (None, None) => {
                    return err(
                        "type",
                        "a force needs `force = [x, y, z]` or `magnitude` (N)".into(),
                    );
                }
                (Some(f), None) => {
                    bounded3(f, limits::FORCE, "force", "a force", "N")?;
                    if azimuth.is_some() || elevation.is_some() {
                        return err(
                            if azimuth.is_some() {
                                "azimuth"
                            } else {
                                "elevation"
                            },
                            "azimuth and elevation go with `magnitude`, not `force`".into(),
                        );
                    }
                }
                (None, Some(m)) => {
                    within(
                        *m,
                        -limits::FORCE,
                        limits::FORCE,
                        "magnitude",
                        "a force",
                        "N",
                    )?;
                    for (k, v) in [("azimuth", azimuth), ("elevation", elevation)] {
                        if let Some(v) = v
                            && !v.is_finite()
                        {
                            return err(k, format!("expected a finite angle, got {v}"));
                        }
                    }
                }
            },
            Perturbation::Torque { torque, .. } => {
                bounded3(torque, limits::TORQUE, "torque", "a torque", "N·m")?;
            }
            Perturbation::Impulse { impulse, .. } => {
                bounded3(impulse, limits::IMPULSE, "impulse", "an impulse", "N·s")?;
            }
            Perturbation::Friction { mu, .. } => {
                within(
                    *mu,
                    0.0,
                    limits::FRICTION,
                    "mu",
                    "a friction coefficient",
                    "",
                )?;
            }
            Perturbation::Lift { height, .. } => {
                if !height.is_finite() || height.abs() > 1.0 {
                    return err(
                        "height",
                        format!("expected a height within ±1 m, got {height}"),
                    );
                }
            }
            Perturbation::Shake {
                axis,
                amplitude,
                frequency,
                ..
            } => {
                if !axis.iter().all(|x| x.is_finite()) || axis.iter().all(|v| *v == 0.0) {
                    return err("axis", "expected a finite, non-zero direction".into());
                }
                if !(amplitude.is_finite() && *amplitude >= 0.0) || *amplitude > 0.2 {
                    return err("amplitude", format!("expected 0..=0.2 m, got {amplitude}"));
                }
                if !(frequency.is_finite() && *frequency > 0.0) || *frequency > 50.0 {
                    return err("frequency", format!("expected (0, 50] Hz, got {frequency}"));
                }
            }
            Perturbation::Rotate { rpy, .. } => {
                bounded3(rpy, 2.0 * std::f64::consts::PI, "rpy", "angles", "rad")?;
            }
            Perturbation::SensorFault {
                dead_fraction,
                noise_std,
                latency,
                ..
            } => {
                if let Some(l) = latency
                    && *l > 10_000
                {
                    return err(
                        "latency",
                        format!("expected at most 10000 samples, got {l}"),
                    );
                }
                unit_interval(*dead_fraction, "dead_fraction")?;
                if let Some(n) = noise_std {
                    non_negative(*n, "noise_std")?;
                }
            }
        }
        Ok(())
    }
}

/// A wrist trajectory (world frame), applied as an offset to the palm pose at t = 0.
#[derive(Clone, Copy, Debug, PartialEq)]
enum WristMotion {
    Lift {
        height: f64,
    },
    Shake {
        axis: Vector3<f64>,
        amplitude: f64,
        frequency: f64,
    },
    Rotate {
        rpy: Vector3<f64>,
    },
}

impl WristMotion {
    /// The palm offset at fraction `s` of the motion (`s` in [0, 1]; beyond: held) and
    /// time `t` since its start.
    fn offset(&self, s: f64, t: f64) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let smooth = 0.5 * (1.0 - (std::f64::consts::PI * s.clamp(0.0, 1.0)).cos());
        match *self {
            WristMotion::Lift { height } => {
                (Vector3::z() * height * smooth, UnitQuaternion::identity())
            }
            WristMotion::Shake {
                axis,
                amplitude,
                frequency,
            } => {
                let a = if s <= 1.0 {
                    amplitude * (2.0 * std::f64::consts::PI * frequency * t).sin()
                } else {
                    0.0
                };
                (
                    axis.try_normalize(1e-12).unwrap_or(Vector3::x()) * a,
                    UnitQuaternion::identity(),
                )
            }
            WristMotion::Rotate { rpy } => (
                Vector3::zeros(),
                UnitQuaternion::from_euler_angles(rpy.x * smooth, rpy.y * smooth, rpy.z * smooth),
            ),
        }
    }
}

/// One compiled event: names resolved, vectors built.
#[derive(Clone, Debug, PartialEq)]
enum Event {
    Payload {
        time: f64,
        mass: f64,
    },
    Force {
        start: f64,
        end: f64,
        force: Vector3<f64>,
    },
    Friction {
        time: f64,
        mu: f64,
    },
    Torque {
        start: f64,
        end: f64,
        torque: Vector3<f64>,
    },
    Impulse {
        time: f64,
        impulse: Vector3<f64>,
    },
    Wrist {
        start: f64,
        end: f64,
        motion: WristMotion,
    },
    SensorFault {
        time: f64,
        pads: std::ops::Range<usize>,
        dead_fraction: f64,
        noise_std: Option<f64>,
        latency: Option<usize>,
    },
}

/// A timeline compiled for a hand, applying itself one physics step at a time.
#[derive(Clone, Debug, PartialEq)]
pub struct Timeline {
    events: Vec<Event>,
    spans: Vec<Span>,
    applied: Vec<bool>,
}

impl Timeline {
    /// Compiles `perturbations` for `hand`: pad names are resolved here, once (a name the
    /// hand does not have is an error at `perturbations.i.pad`).
    pub fn new(perturbations: &[Perturbation], hand: &HandModel) -> Result<Timeline, FieldError> {
        let npads = hand.pads.len();
        let mut events = Vec::with_capacity(perturbations.len());
        for (i, p) in perturbations.iter().enumerate() {
            events.push(match p {
                Perturbation::Payload { time, mass } => Event::Payload {
                    time: *time,
                    mass: *mass,
                },
                Perturbation::Force { start, end, .. } => Event::Force {
                    start: *start,
                    end: *end,
                    force: p.force_vector().unwrap_or_default(),
                },
                Perturbation::Friction { time, mu } => Event::Friction {
                    time: *time,
                    mu: *mu,
                },
                Perturbation::Torque { start, end, torque } => Event::Torque {
                    start: *start,
                    end: *end,
                    torque: Vector3::from(*torque),
                },
                Perturbation::Impulse { time, impulse } => Event::Impulse {
                    time: *time,
                    impulse: Vector3::from(*impulse),
                },
                Perturbation::Lift { start, end, height } => Event::Wrist {
                    start: *start,
                    end: *end,
                    motion: WristMotion::Lift { height: *height },
                },
                Perturbation::Shake {
                    start,
                    end,
                    axis,
                    amplitude,
                    frequency,
                } => Event::Wrist {
                    start: *start,
                    end: *end,
                    motion: WristMotion::Shake {
                        axis: Vector3::from(*axis),
                        amplitude: *amplitude,
                        frequency: *frequency,
                    },
                },
                Perturbation::Rotate { start, end, rpy } => Event::Wrist {
                    start: *start,
                    end: *end,
                    motion: WristMotion::Rotate {
                        rpy: Vector3::from(*rpy),
                    },
                },
                Perturbation::SensorFault {
                    time,
                    pad,
                    dead_fraction,
                    noise_std,
                    latency,
                } => {
                    let pads = match pad {
                        None => 0..npads,
                        Some(n) => {
                            let k =
                                hand.pads.iter().position(|q| &q.name == n).ok_or_else(|| {
                                    let names: Vec<&str> =
                                        hand.pads.iter().map(|q| q.name.as_str()).collect();
                                    FieldError::at(
                                        &["perturbations", &i.to_string(), "pad"],
                                        format!(
                                            "no pad '{n}' on this hand (expected one of: {})",
                                            names.join(", ")
                                        ),
                                    )
                                })?;
                            k..k + 1
                        }
                    };
                    Event::SensorFault {
                        time: *time,
                        pads,
                        dead_fraction: *dead_fraction,
                        noise_std: *noise_std,
                        latency: *latency,
                    }
                }
            });
        }
        Ok(Timeline {
            events,
            spans: perturbations.iter().map(|p| p.span()).collect(),
            applied: vec![false; perturbations.len()],
        })
    }

    /// When each perturbation acts, in the order given.
    pub fn spans(&self) -> &[Span] {
        &self.spans
    }

    /// The start of each perturbation, s.
    pub fn starts(&self) -> Vec<f64> {
        self.spans.iter().map(|s| s.start).collect()
    }

    /// Applies what is due before the physics step at time `t` (step `dt` s): one-off
    /// events once, the object's external wrench for this step, and the palm target of a
    /// driven palm (relative to its pose `palm0` at t = 0).
    pub fn apply(
        &mut self,
        t: f64,
        dt: f64,
        palm0: &Isometry3<f64>,
        world: &mut World,
        obj: usize,
        tactile: &mut TactileSystem,
    ) -> Result<(), SimError> {
        let mut force = Vector3::zeros();
        let mut torque = Vector3::zeros();
        let mut palm_target = *palm0;
        for (e, applied) in self.events.iter().zip(self.applied.iter_mut()) {
            match e {
                Event::Payload { time, mass } if !*applied && t >= *time => {
                    world.add_object_mass(obj, *mass)?;
                    *applied = true;
                }
                Event::Friction { time, mu } if !*applied && t >= *time => {
                    world.set_object_friction(obj, *mu)?;
                    *applied = true;
                }
                Event::Force {
                    start,
                    end,
                    force: f,
                } if t >= *start && t < *end => force += f,
                Event::Torque {
                    start,
                    end,
                    torque: m,
                } if t >= *start && t < *end => torque += m,
                Event::Impulse { time, impulse } if !*applied && t >= *time => {
                    force += impulse / dt;
                    *applied = true;
                }
                Event::Wrist { start, end, motion } if t >= *start => {
                    let s = (t - start) / (end - start).max(dt);
                    let (dp, dr) = motion.offset(s, t - start);
                    palm_target = Isometry3::from_parts(
                        nalgebra::Translation3::from(palm_target.translation.vector + dp),
                        dr * palm_target.rotation,
                    );
                }
                Event::SensorFault {
                    time,
                    pads,
                    dead_fraction,
                    noise_std,
                    latency,
                } if !*applied && t >= *time => {
                    for p in pads.clone() {
                        let s = tactile.sensor_mut(p);
                        let n = s.len();
                        // Deterministic choice, spread over the grid.
                        let count = (dead_fraction.clamp(0.0, 1.0) * n as f64).round() as usize;
                        let dead: Vec<usize> = (0..count).map(|i| (i * n) / count.max(1)).collect();
                        s.kill_taxels(&dead);
                        if let Some(sd) = noise_std {
                            s.set_noise_std(*sd);
                        }
                        if let Some(l) = latency {
                            s.set_latency(*l);
                        }
                    }
                    *applied = true;
                }
                _ => {}
            }
        }
        world.set_object_external_wrench(obj, force, torque);
        if world.is_palm_driven() {
            world.set_palm_target(palm_target)?;
        }
        Ok(())
    }

    /// The settled windows: from `settle_after` s after the end of every perturbation
    /// begun so far to the start of the next one, the last one open-ended (one window
    /// from `settle_after` when there is none).
    pub fn settled_windows(&self, settle_after: f64) -> Vec<(f64, f64)> {
        let mut spans: Vec<(f64, f64)> = self.spans.iter().map(|s| (s.start, s.end)).collect();
        spans.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut out = Vec::new();
        let mut ended = 0.0_f64;
        for (i, (_, end)) in spans.iter().enumerate() {
            ended = ended.max(*end);
            let next = spans.get(i + 1).map_or(f64::INFINITY, |s| s.0);
            if ended + settle_after < next {
                out.push((ended + settle_after, next));
            }
        }
        if spans.is_empty() {
            out.push((settle_after, f64::INFINITY));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(toml_text: &str) -> Perturbation {
        toml::from_str(toml_text).unwrap()
    }

    #[test]
    fn a_force_given_by_magnitude_and_angles_points_where_they_say() {
        let p = parse(
            "type = \"force\"\nstart = 0.1\nend = 0.2\nmagnitude = 2.0\nazimuth = 1.5707963267948966",
        );
        let f = p.force_vector().unwrap();
        assert!((f - Vector3::new(0.0, 2.0, 0.0)).norm() < 1e-12, "{f}");
        let q = parse("type = \"force\"\nstart = 0.1\nend = 0.2\nforce = [0.0, 2.0, 0.0]");
        assert_eq!(q.force_vector(), Some(Vector3::new(0.0, 2.0, 0.0)));
    }

    #[test]
    fn spans_say_which_key_a_bad_time_is_at() {
        let p = parse("type = \"payload\"\ntime = 3.0\nmass = 0.1");
        assert_eq!(p.validate(2.0, 0.1).unwrap_err().key, "time");
        let p = parse("type = \"lift\"\nstart = 0.5\nend = 0.4\nheight = 0.1");
        assert_eq!(p.validate(2.0, 0.1).unwrap_err().key, "end");
        let p = parse("type = \"torque\"\nstart = 0.1\nend = 0.4\ntorque = [0.0, 0.0, 1e30]");
        assert_eq!(p.validate(2.0, 0.1).unwrap_err().key, "torque");
        let p = parse("type = \"payload\"\ntime = 0.1\nmass = 1e30");
        assert_eq!(p.validate(2.0, 0.1).unwrap_err().key, "mass");
    }

    #[test]
    fn settled_windows_open_after_each_perturbation_and_close_at_the_next() {
        let ps = [
            parse("type = \"payload\"\ntime = 0.2\nmass = 0.1"),
            parse("type = \"force\"\nstart = 1.0\nend = 1.5\nforce = [1.0, 0.0, 0.0]"),
        ];
        let hand = HandModel::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/hands/four_finger/hand.toml"
        ))
        .unwrap();
        let tl = Timeline::new(&ps, &hand).unwrap();
        assert_eq!(tl.starts(), vec![0.2, 1.0]);
        assert_eq!(
            tl.settled_windows(0.3),
            vec![(0.5, 1.0), (1.8, f64::INFINITY)]
        );
        assert_eq!(
            Timeline::new(&[], &hand).unwrap().settled_windows(0.3),
            vec![(0.3, f64::INFINITY)]
        );
    }

    #[test]
    fn a_sensor_fault_on_a_pad_the_hand_lacks_names_the_pads_it_has() {
        let hand = HandModel::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/hands/four_finger/hand.toml"
        ))
        .unwrap();
        let p = parse("type = \"sensor_fault\"\ntime = 0.2\npad = \"pinky\"\ndead_fraction = 0.5");
        let e = Timeline::new(&[p], &hand).unwrap_err();
        assert_eq!(e.key, "perturbations.0.pad");
        assert!(
            e.message.contains("'pinky'") && e.message.contains("thumb"),
            "{e}"
        );
    }
}
