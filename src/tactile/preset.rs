//! Named sensor presets: sensor models with figures from published sensors.
//!
//! Each preset is a [`SensorModel`] with the figures its sources give, converted to this
//! model's units (Pa per taxel, samples; the sample rate in Hz, turned into physics steps
//! for the world's dt by [`SensorPreset::model`]). Where a source gives
//! no figure the value is an assumption, and [`SensorPreset::provenance`] says so. The
//! README's table cites each source.
//!
//! - `ideal`: no noise, no quantisation, every physics step (the default).
//! - `capacitive_fingertip`: a pressure-only capacitive fingertip array of the kind fitted
//!   to the iCub hand (Schmitz et al., "A Tactile Sensor for the Fingertips of the Humanoid
//!   Robot iCub", IROS 2010: 12 taxels on a 14.5 × 13 mm fingertip, soft silicone
//!   dielectric; Jamali et al., "A New Design of a Fingertip for the iCub Hand", IROS 2015:
//!   forces down to 0.05 N detected, no cross-talk between taxels, hysteresis). The 0.05 N
//!   threshold over a 16 mm² taxel is 3.2 kPa, taken as 3 σ: σ = 1.06 kPa.
//! - `magnetic_3axis`: a 3-axis Hall-effect soft skin of the uSkin kind (Tomo et al.,
//!   "Design and Characterization of a Three-Axis Hall Effect-Based Soft Skin Sensor",
//!   Sensors 16(4):491, 2016: minimal detectable force about 1 gf, calibrated to 1450 gf,
//!   temperature drift compensated; XELA Robotics, "Tactile Sensor (XR1944) Instruction
//!   Manual", 2020: 4 × 4 cells, no more than 3 N normal force per cell, uncalibrated by the
//!   vendor, crosstalk between modules possible). 1 gf over a 4.75 mm pitch (22.6 mm²) is
//!   434 Pa, taken as 3 σ: σ = 150 Pa; the 3 N overload over the same cell is 133 kPa, the
//!   full scale.

use super::SensorModel;
use serde::{Deserialize, Serialize};

/// A named sensor model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorPreset {
    /// No corruption at all.
    Ideal,
    /// A pressure-only capacitive fingertip array (iCub-like).
    CapacitiveFingertip,
    /// A 3-axis Hall-effect soft skin (uSkin-like).
    #[serde(rename = "magnetic_3axis")]
    Magnetic3axis,
}

/// Where one figure of a preset comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Provenance {
    /// The model field.
    pub field: &'static str,
    /// Its value, as text with units.
    pub value: &'static str,
    /// The source and how the value follows from it, or `"assumed: ..."`.
    pub source: &'static str,
}

impl SensorPreset {
    /// Every preset, in documentation order.
    pub const ALL: [SensorPreset; 3] = [
        SensorPreset::Ideal,
        SensorPreset::CapacitiveFingertip,
        SensorPreset::Magnetic3axis,
    ];

    /// Its name in scenario files.
    pub fn name(&self) -> &'static str {
        match self {
            SensorPreset::Ideal => "ideal",
            SensorPreset::CapacitiveFingertip => "capacitive_fingertip",
            SensorPreset::Magnetic3axis => "magnetic_3axis",
        }
    }

    /// Whether the sensor it models measures shear per taxel.
    pub fn three_axis(&self) -> Option<bool> {
        match self {
            SensorPreset::Ideal => None,
            SensorPreset::CapacitiveFingertip => Some(false),
            SensorPreset::Magnetic3axis => Some(true),
        }
    }

    /// The sample rate of the sensor it models, Hz (`None`: every physics step).
    pub fn rate_hz(&self) -> Option<f64> {
        match self {
            SensorPreset::Ideal => None,
            SensorPreset::CapacitiveFingertip => Some(50.0),
            SensorPreset::Magnetic3axis => Some(100.0),
        }
    }

    /// The sensor model at a physics step of `dt` s: an error (key `rate_hz`) when the
    /// preset's sample period is not a whole number of steps.
    pub fn model(&self, dt: f64) -> Result<SensorModel, crate::validate::FieldError> {
        let rate_divisor = crate::validate::rate_steps(None, None, dt, self.rate_hz())?;
        Ok(SensorModel {
            rate_divisor: rate_divisor.unwrap_or(1),
            ..self.figures()
        })
    }

    /// The preset's figures, sampling every physics step (its rate, [`Self::rate_hz`], is
    /// applied by [`Self::model`]).
    pub(crate) fn figures(&self) -> SensorModel {
        match self {
            SensorPreset::Ideal => SensorModel::default(),
            SensorPreset::CapacitiveFingertip => SensorModel {
                gain_std: 0.10,
                noise_std: 1.06e3,
                drift_std: 50.0,
                crosstalk: 0.0,
                adc_bits: Some(12),
                full_scale: 200e3,
                dead_fraction: 0.02,
                latency: 1,
                lag_tau: 0.01,
                ..SensorModel::default()
            },
            SensorPreset::Magnetic3axis => SensorModel {
                gain_std: 0.10,
                noise_std: 150.0,
                drift_std: 20.0,
                crosstalk: 0.02,
                adc_bits: Some(16),
                full_scale: 133e3,
                dead_fraction: 0.02,
                latency: 1,
                lag_tau: 0.005,
                ..SensorModel::default()
            },
        }
    }

    /// Where each figure comes from.
    pub fn provenance(&self) -> &'static [Provenance] {
        const CAPACITIVE: &[Provenance] = &[
            p(
                "three_axis",
                "false",
                "Schmitz 2010: capacitive pressure taxels",
            ),
            p(
                "noise_std",
                "1.06 kPa",
                "Jamali 2015: 0.05 N detected; over a 16 mm² taxel (Schmitz 2010: 12 taxels on 14.5 × 13 mm) that is 3.2 kPa = 3 σ",
            ),
            p(
                "crosstalk",
                "0",
                "Jamali 2015: no cross-talk between taxels",
            ),
            p("gain_std", "10 %", "assumed: per-taxel calibration spread"),
            p(
                "drift_std",
                "50 Pa/√s",
                "assumed: capacitive drift with temperature",
            ),
            p(
                "adc_bits",
                "12",
                "assumed: resolution as reported after drift compensation",
            ),
            p("full_scale", "200 kPa", "assumed: about 3 N over one taxel"),
            p(
                "rate_hz",
                "50 Hz",
                "assumed: a serial-bus skin read at 50 Hz",
            ),
            p("latency", "1 sample", "assumed: one bus transfer"),
            p("lag_tau", "10 ms", "assumed: silicone-foam dielectric"),
            p("dead_fraction", "2 %", "assumed: wear"),
        ];
        const MAGNETIC: &[Provenance] = &[
            p("three_axis", "true", "Tomo 2016: 3-axis force per sensor"),
            p(
                "noise_std",
                "150 Pa",
                "Tomo 2016: about 1 gf detectable; over a 4.75 mm pitch (XR1944: 4 × 4 cells) that is 434 Pa = 3 σ",
            ),
            p(
                "full_scale",
                "133 kPa",
                "XR1944 manual: at most 3 N normal force per cell, over 22.6 mm²",
            ),
            p(
                "gain_std",
                "10 %",
                "assumed; XR1944 manual: the vendor does not calibrate",
            ),
            p(
                "crosstalk",
                "2 %",
                "assumed; XR1944 manual: magnetic crosstalk between modules possible",
            ),
            p(
                "drift_std",
                "20 Pa/√s",
                "assumed; Tomo 2016: temperature drift compensated",
            ),
            p("adc_bits", "16", "assumed: a 16-bit magnetometer"),
            p("rate_hz", "100 Hz", "assumed: 100 Hz read-out"),
            p("latency", "1 sample", "assumed: one bus transfer"),
            p("lag_tau", "5 ms", "assumed: soft silicone skin"),
            p("dead_fraction", "2 %", "assumed: wear"),
        ];
        match self {
            SensorPreset::Ideal => &[],
            SensorPreset::CapacitiveFingertip => CAPACITIVE,
            SensorPreset::Magnetic3axis => MAGNETIC,
        }
    }
}

const fn p(field: &'static str, value: &'static str, source: &'static str) -> Provenance {
    Provenance {
        field,
        value,
        source,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_is_a_valid_model_and_says_where_its_figures_come_from() {
        for p in SensorPreset::ALL {
            let m = p.model(0.001).unwrap();
            m.validate().unwrap();
            let d = SensorModel::default();
            // Every field a preset changes from the ideal sensor has a provenance line.
            let changed = [
                ("gain_std", m.gain_std != d.gain_std),
                ("noise_std", m.noise_std != d.noise_std),
                ("drift_std", m.drift_std != d.drift_std),
                ("crosstalk", m.crosstalk != d.crosstalk),
                ("adc_bits", m.adc_bits != d.adc_bits),
                ("full_scale", m.full_scale != d.full_scale),
                ("dead_fraction", m.dead_fraction != d.dead_fraction),
                ("rate_hz", m.rate_divisor != d.rate_divisor),
                ("latency", m.latency != d.latency),
                ("lag_tau", m.lag_tau != d.lag_tau),
            ];
            for (field, c) in changed {
                if c {
                    assert!(
                        p.provenance().iter().any(|x| x.field == field),
                        "{}: {field} has no source",
                        p.name()
                    );
                }
            }
        }
    }

    #[test]
    fn preset_rates_are_the_same_in_hz_at_any_step_that_divides_them() {
        for dt in [0.0005, 0.001, 0.002] {
            let m = SensorPreset::CapacitiveFingertip.model(dt).unwrap();
            assert!((m.rate_divisor as f64 * dt - 0.02).abs() < 1e-12, "{dt}");
            let m = SensorPreset::Magnetic3axis.model(dt).unwrap();
            assert!((m.rate_divisor as f64 * dt - 0.01).abs() < 1e-12, "{dt}");
        }
        assert_eq!(SensorPreset::Ideal.model(0.003).unwrap().rate_divisor, 1);
        let e = SensorPreset::Magnetic3axis.model(0.003).unwrap_err();
        assert_eq!(e.key, "rate_hz");
    }

    #[test]
    fn the_noise_figures_follow_from_the_published_thresholds() {
        // 3 σ = the least detectable force over one taxel.
        let cap = SensorPreset::CapacitiveFingertip.model(0.001).unwrap();
        let taxel = 14.5e-3 * 13e-3 / 12.0;
        assert!((3.0 * cap.noise_std - 0.05 / taxel).abs() / (0.05 / taxel) < 0.05);
        let mag = SensorPreset::Magnetic3axis.model(0.001).unwrap();
        let cell = 4.75e-3_f64.powi(2);
        let gf = 9.80665e-3;
        assert!((3.0 * mag.noise_std - gf / cell).abs() / (gf / cell) < 0.05);
        assert!((mag.full_scale - 3.0 / cell).abs() / (3.0 / cell) < 0.01);
    }
}
