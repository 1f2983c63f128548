//! The controllers by kind: the one list of them, their names, and how each is built.

use super::{Controller, ControllerConfig};
use crate::model::HandModel;
use serde::{Deserialize, Serialize};

/// A refinement controller. Names are kebab-case everywhere (files, flags, outputs);
/// adding a controller means its module plus a variant here.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
#[value(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// Holds the planned joint targets; never refines.
    OpenLoop,
    /// Pushes every pad along its normal while its slip indicator is high.
    Grip,
    /// A projected gradient step on the lesson's cost.
    Gradient,
    /// The force-level QP (`refine::ForceQpController`, the default).
    #[default]
    Qp,
    /// The lesson's joint-space QP (`refine::QpController`).
    QpLesson,
}

impl ControllerKind {
    /// Every kind, in the order tables list them.
    pub const ALL: [ControllerKind; 5] = [
        ControllerKind::OpenLoop,
        ControllerKind::Grip,
        ControllerKind::Gradient,
        ControllerKind::Qp,
        ControllerKind::QpLesson,
    ];

    /// The kebab-case name (`open-loop`, `qp-lesson`).
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::OpenLoop => "open-loop",
            ControllerKind::Grip => "grip",
            ControllerKind::Gradient => "gradient",
            ControllerKind::Qp => "qp",
            ControllerKind::QpLesson => "qp-lesson",
        }
    }

    /// Every name, comma-separated (for messages).
    pub fn names() -> String {
        Self::ALL.map(|k| k.name()).join(", ")
    }

    /// Builds the controller for `hand`, with `pitches` the taxel pitch of each pad (m).
    pub fn build(
        self,
        hand: &HandModel,
        pitches: &[f64],
        cfg: &ControllerConfig,
    ) -> Box<dyn Controller> {
        match self {
            ControllerKind::OpenLoop => Box::new(super::OpenLoop::new(hand.num_joints(), cfg)),
            ControllerKind::Grip => Box::new(super::GripController::new(hand, pitches, cfg)),
            ControllerKind::Gradient => {
                Box::new(super::GradientController::new(hand, pitches, cfg))
            }
            ControllerKind::Qp => Box::new(super::ForceQpController::new(hand, pitches, cfg)),
            ControllerKind::QpLesson => Box::new(super::QpController::new(hand, pitches, cfg)),
        }
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is not a controller.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown controller '{name}' (expected one of {all})", name = .0, all = ControllerKind::names())]
pub struct UnknownController(pub String);

impl<'de> Deserialize<'de> for ControllerKind {
    /// From its name; an unknown name says which names there are.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

impl std::str::FromStr for ControllerKind {
    type Err = UnknownController;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| UnknownController(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_through_serde_clap_and_from_str() {
        use clap::ValueEnum;
        for k in ControllerKind::ALL {
            let json = serde_json::to_string(&k).unwrap();
            assert_eq!(json, format!("\"{}\"", k.name()));
            assert_eq!(serde_json::from_str::<ControllerKind>(&json).unwrap(), k);
            assert_eq!(k.name().parse::<ControllerKind>().unwrap(), k);
            assert_eq!(k.to_possible_value().unwrap().get_name(), k.name());
        }
        assert!("qp_lesson".parse::<ControllerKind>().is_err());
    }
}
