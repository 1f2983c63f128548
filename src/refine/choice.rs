//! A controller to run: a built-in kind, or one its caller builds for every run (the
//! Python module's controllers in a Monte Carlo study).

use super::{Controller, ControllerConfig, ControllerKind};
use crate::model::HandModel;
use std::sync::Arc;

/// Builds a fresh controller for one run: from the hand, the scenario's controller
/// settings and the prior friction belief μ̂ (never the true friction).
pub type BuildController =
    dyn Fn(&HandModel, &ControllerConfig, f64) -> Box<dyn Controller> + Send + Sync;

/// A controller a study or a scenario run can build, once per run.
#[derive(Clone)]
pub enum ControllerChoice {
    /// A built-in controller.
    Builtin(ControllerKind),
    /// A controller from outside the crate, under its own name.
    Custom {
        /// Its name in records and tables (`[A-Za-z0-9_.-]+`, not a built-in's name).
        name: String,
        /// Builds it for a run.
        build: Arc<BuildController>,
    },
}

/// A custom controller's name that cannot be used.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("controller name '{0}': expected letters, digits, '_', '.' or '-', and not a built-in controller's name ({all})", all = ControllerKind::names())]
pub struct BadControllerName(pub String);

impl ControllerChoice {
    /// A custom controller, its name checked: non-empty, `[A-Za-z0-9_.-]+` (it lands in
    /// CSV and JSON files), and not one of the built-in names.
    pub fn custom(
        name: impl Into<String>,
        build: Arc<BuildController>,
    ) -> Result<Self, BadControllerName> {
        let name = name.into();
        let ok = !name.is_empty()
            && name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '-'))
            && name.parse::<ControllerKind>().is_err();
        if ok {
            Ok(ControllerChoice::Custom { name, build })
        } else {
            Err(BadControllerName(name))
        }
    }

    /// Its name: the kind's (`qp`, `open-loop`, ...) or the custom one.
    pub fn name(&self) -> &str {
        match self {
            ControllerChoice::Builtin(k) => k.name(),
            ControllerChoice::Custom { name, .. } => name,
        }
    }

    /// The built-in kind, if it is one.
    pub fn kind(&self) -> Option<ControllerKind> {
        match self {
            ControllerChoice::Builtin(k) => Some(*k),
            ControllerChoice::Custom { .. } => None,
        }
    }

    /// Builds it for `hand`, with `pitches` the taxel pitch of each pad (m) and `mu` the
    /// prior friction belief.
    pub fn build(
        &self,
        hand: &HandModel,
        pitches: &[f64],
        cfg: &ControllerConfig,
        mu: f64,
    ) -> Box<dyn Controller> {
        match self {
            ControllerChoice::Builtin(k) => k.build(hand, pitches, cfg),
            ControllerChoice::Custom { build, .. } => build(hand, cfg, mu),
        }
    }
}

impl From<ControllerKind> for ControllerChoice {
    fn from(k: ControllerKind) -> Self {
        ControllerChoice::Builtin(k)
    }
}

impl PartialEq for ControllerChoice {
    /// Choices are the same when their names are (a study runs each name once).
    fn eq(&self, other: &Self) -> bool {
        self.name() == other.name()
    }
}

impl std::fmt::Display for ControllerChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::fmt::Debug for ControllerChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ControllerChoice::Builtin(k) => write!(f, "Builtin({k})"),
            ControllerChoice::Custom { name, .. } => write!(f, "Custom({name})"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn open_loop() -> Arc<BuildController> {
        Arc::new(|h: &HandModel, c: &ControllerConfig, _mu: f64| {
            ControllerKind::OpenLoop.build(h, &[], c)
        })
    }

    #[test]
    fn custom_names_are_checked() {
        assert!(ControllerChoice::custom("my-grip_2.0", open_loop()).is_ok());
        for bad in ["", "qp", "open-loop", "a,b", "a b", "é"] {
            let e = ControllerChoice::custom(bad, open_loop()).unwrap_err();
            assert_eq!(e.0, bad);
            assert!(e.to_string().contains("qp-lesson"), "{e}");
        }
    }

    #[test]
    fn choices_compare_by_name() {
        let a = ControllerChoice::custom("mine", open_loop()).unwrap();
        let b = ControllerChoice::custom("mine", open_loop()).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, ControllerChoice::from(ControllerKind::Qp));
        assert_eq!(ControllerChoice::from(ControllerKind::Qp).name(), "qp");
        assert_eq!(a.kind(), None);
        let e = crate::validate::distinct(&[a.clone(), b], "controllers").unwrap_err();
        assert!(
            e.message.contains("'mine' is listed twice"),
            "{}",
            e.message
        );
    }
}
