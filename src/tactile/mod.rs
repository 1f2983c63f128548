//! Tactile sensing: taxel layouts on the fingertip pads, maps synthesised from the
//! physics, and the sensor model that corrupts them.

mod layout;
mod preset;
mod sensor;
mod synthesis;

pub use layout::{Taxel, TaxelLayout};
pub use preset::{Provenance, SensorPreset};
pub use sensor::{PadSensor, Reading, SensorModel, pad_seed};
pub use synthesis::{PadGeometry, PadLoad, PadMap, Synthesizer, partial_slip_traction};

use crate::model::HandModel;
use crate::sim::{GroundTruth, World};

/// The taxel pitch of each pad of `hand`, m (what the controllers scale position errors by).
pub fn pad_pitches(hand: &HandModel) -> Vec<f64> {
    hand.pads
        .iter()
        .map(|p| TaxelLayout::new(&p.shape, &p.taxels).pitch)
        .collect()
}

/// Synthesis plus one sensor per pad: the whole tactile layer of a trial.
#[derive(Clone, Debug)]
pub struct TactileSystem {
    /// The synthesiser (pads, layouts).
    pub synth: Synthesizer,
    sensors: Vec<PadSensor>,
    truth: Vec<PadMap>,
    readings: Vec<Reading>,
    written: Vec<bool>,
}

impl TactileSystem {
    /// One sensor per pad of `hand`, all with `model`; pad `i` draws from the stream
    /// [`pad_seed`]`(seed, i)`.
    pub fn new(
        hand: &HandModel,
        model: &SensorModel,
        seed: u64,
    ) -> Result<Self, crate::validate::FieldError> {
        Self::with_models(hand, &vec![model.clone(); hand.pads.len()], seed)
    }

    /// One model per pad.
    pub fn with_models(
        hand: &HandModel,
        models: &[SensorModel],
        seed: u64,
    ) -> Result<Self, crate::validate::FieldError> {
        let synth = Synthesizer::new(hand);
        if models.len() != synth.pads.len() {
            return Err(crate::validate::FieldError::new(
                "models",
                format!(
                    "expected {} sensor models, got {}",
                    synth.pads.len(),
                    models.len()
                ),
            ));
        }
        let mut sensors = Vec::new();
        for (i, (p, m)) in synth.pads.iter().zip(models).enumerate() {
            m.validate()
                .map_err(|e| e.under(&format!("pads.{}", p.name)))?;
            sensors.push(PadSensor::new(
                m,
                p.layout.rows,
                p.layout.cols,
                p.grid.three_axis,
                pad_seed(seed, i),
            ));
        }
        let truth = synth.empty_maps();
        let readings: Vec<Reading> = synth
            .pads
            .iter()
            .map(|p| Reading::zeros(p.layout.len(), p.grid.three_axis))
            .collect();
        let written = vec![true; readings.len()];
        Ok(TactileSystem {
            synth,
            sensors,
            truth,
            readings,
            written,
        })
    }

    /// One physics step: synthesise the true maps from the world's contacts and advance
    /// every sensor. Returns whether the sensors took a new sample.
    pub fn step(&mut self, world: &World, truth: &GroundTruth) -> bool {
        self.synth.synthesize(world, truth, &mut self.truth);
        let maps = std::mem::take(&mut self.truth);
        let sampled = self.step_with_maps(&maps, world.dt());
        self.truth = maps;
        sampled
    }

    /// Advances every sensor one physics step of `dt` with given true maps (replay, tests).
    pub fn step_with_maps(&mut self, maps: &[PadMap], dt: f64) -> bool {
        let mut sampled = false;
        for (i, s) in self.sensors.iter_mut().enumerate() {
            // The readings are ours alone, so each still holds the previous step's.
            let k = s.step_kept(&maps[i], dt, &mut self.readings[i]);
            sampled |= k.sampled;
            self.written[i] = k.written;
        }
        sampled
    }

    /// Per pad, whether the last step wrote its reading; `false`: the reading is the one
    /// of the step before, bit for bit (between two samples of a sensor slower than the
    /// physics). All `true` before the first step.
    pub fn written(&self) -> &[bool] {
        &self.written
    }

    /// The sensors' current readings (what estimators and controllers may use).
    pub fn readings(&self) -> &[Reading] {
        &self.readings
    }

    /// The true maps of the last step (for metrics and plots only).
    pub fn true_maps(&self) -> &[PadMap] {
        &self.truth
    }

    /// The sensor of pad `i` (to inject faults).
    pub fn sensor_mut(&mut self, i: usize) -> &mut PadSensor {
        &mut self.sensors[i]
    }
}
