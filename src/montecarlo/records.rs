//! The records of `trials.jsonl`: one per trial, its draw and its result under each controller.

use super::*;

/// One line of `trials.jsonl`: a trial's draw and its result under each controller.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct TrialRecord {
    /// Trial index.
    pub trial: u64,
    /// The scenario seed the trial ran with.
    pub seed: u64,
    /// The drawn parameter values, by name.
    pub params: BTreeMap<String, f64>,
    /// Why the draw is not a valid scenario (the trial is left out of the statistics).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub invalid: Option<String>,
    /// Per controller, in the study's order.
    pub results: Vec<ControllerResult>,
}

/// One controller's result on a trial.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ControllerResult {
    /// The controller.
    pub controller: String,
    /// Every `[expect]` check passed (held, when the scenario has none); false on error.
    pub success: bool,
    /// What happened (absent when the trial could not run).
    pub outcome: Option<TrialMetrics>,
    /// A panic, a failed setup or a diverged simulation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// The figures of one controller's trial. Lengths in m, forces in N, times in s; `None`
/// for a value that was not finite.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct TrialMetrics {
    /// What happened to the object (`held`, `lost`, `dropped`, `diverged`: see
    /// [`crate::outcome`]).
    pub result: crate::outcome::GraspOutcome,
    /// Held: enough pads in true contact at the end, within `held_within` of the plan.
    pub held: bool,
    /// Nothing of the hand touches the object at the end.
    pub dropped: bool,
    /// The physics diverged.
    pub diverged: bool,
    /// Largest displacement in the palm frame.
    pub max_slip: Option<f64>,
    /// Largest sliding distance at one pad.
    pub contact_slip: Option<f64>,
    /// Final displacement.
    pub final_slip: Option<f64>,
    /// Least true friction margin over the planned pads during the main phase.
    pub min_margin: Option<f64>,
    /// Per perturbation: how long after its start the true margin came back above
    /// `runner::RECOVERY_MARGIN` to stay (`None`: never).
    pub recovered_after: Vec<Option<f64>>,
    /// The `[expect]` checks that failed.
    pub failed_checks: Vec<String>,
    /// Controller statuses, counted.
    pub statuses: BTreeMap<String, u64>,
    /// The slip flag against true slip over the trial.
    #[serde(default)]
    pub slip_flag: SlipFlagCounts,
    /// Share of the settled ticks (from 0.3 s after each perturbation's end) whose true
    /// minimum margin is above 0.01 N: see [`crate::metrics::Settling`].
    #[serde(default)]
    pub settled_margin_share: Option<f64>,
    /// The normal forces' oscillation above 3 Hz in the settled window, as a share of
    /// their mean (the worst planned pad).
    #[serde(default)]
    pub force_ripple: Option<f64>,
}

/// One trial's slip flag against true slip (per pad per tick).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct SlipFlagCounts {
    /// Flagged and sliding.
    pub tp: u64,
    /// Flagged, not sliding.
    pub fp: u64,
    /// Not flagged, sliding.
    pub fn_: u64,
    /// Episodes of true slip.
    pub episodes: u64,
    /// Episodes flagged during them.
    pub detected: u64,
    /// Median detection delay over the detected episodes, s.
    pub median_delay: Option<f64>,
}
