//! A standard (frame) camera beside the event camera, for the RGB peer (I2D-Loc): M3ED's OVC RGB
//! camera, written as `/ovc/rgb` (data-formats.md §1.2).
//!
//! It shares the event camera's intrinsics and resolution and sits `baseline_m` metres along the
//! event camera's x axis (`baseline_m` = 0: the same optical centre, so its frames and the event
//! stream see one image). A frame at time t is the mean of `exposure_samples` renders spread
//! evenly over the exposure `[t − exposure/2, t + exposure/2]` (motion blur; the timestamp is
//! the middle of the exposure), times `gain`, with shot noise (Gaussian, variance v / full-well
//! photons, in units of full scale) and read noise (Gaussian, `read_noise` of full scale) when
//! set; clamped to [0, 1] and stored as linear 8-bit values. The scene's albedos are grey, so the
//! three channels are equal. A low-light run lowers `gain`'s input light with `light` (< 1) and
//! raises `gain` to compensate, which raises the noise with it.

use rand::SeedableRng;
use rand::RngExt;
use rand_distr::StandardNormal;
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

/// Settings of the standard camera; `rate_hz` = 0 (the default) means none.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StandardCameraConfig {
    /// Frame rate, Hz (M3ED's OVC: 25); 0 = no standard camera.
    pub rate_hz: f64,
    /// Exposure time, µs.
    pub exposure_us: i64,
    /// Renders averaged over the exposure (1 = no motion blur).
    pub exposure_samples: usize,
    /// Scene light reaching the sensor, relative to the event camera's (1 = day; below 1 a dim
    /// scene).
    pub light: f64,
    /// Sensor gain applied to the collected light.
    pub gain: f64,
    /// Photons at full scale for the shot noise (0 = none).
    pub full_well_photons: f64,
    /// Read-noise standard deviation, fraction of full scale (0 = none).
    pub read_noise: f64,
    /// Offset of the camera along the event camera's x axis, m.
    pub baseline_m: f64,
}

impl Default for StandardCameraConfig {
    fn default() -> Self {
        StandardCameraConfig {
            rate_hz: 0.0,
            exposure_us: 5_000,
            exposure_samples: 4,
            light: 1.0,
            gain: 1.0,
            full_well_photons: 10_000.0,
            read_noise: 0.002,
            baseline_m: 0.06,
        }
    }
}

impl StandardCameraConfig {
    /// The low-light setting: a twentieth of the light, gain 20 (the same mean brightness, much
    /// more noise), a longer exposure (more blur).
    pub fn low_light(self) -> Self {
        StandardCameraConfig { light: crate::esim::LOW_LIGHT, gain: 20.0, exposure_us: 20_000, ..self }
    }

    /// Whether the run has a standard camera.
    pub fn enabled(&self) -> bool {
        self.rate_hz > 0.0
    }

    /// Checks the settings; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let finite_non_negative = |name: &'static str, v: f64| {
            if v.is_finite() && v >= 0.0 { Ok(()) } else { Err((name, format!("{v} must be finite and not negative"))) }
        };
        finite_non_negative("standard_camera.rate_hz", self.rate_hz)?;
        if !self.enabled() {
            return Ok(());
        }
        if self.rate_hz > 1_000.0 {
            return Err(("standard_camera.rate_hz", format!("{} Hz is more than 1 000 Hz", self.rate_hz)));
        }
        if self.exposure_us <= 0 || self.exposure_us as f64 > 1e6 / self.rate_hz {
            return Err(("standard_camera.exposure_us", format!("{} µs must be positive and at most one frame period", self.exposure_us)));
        }
        if self.exposure_samples == 0 || self.exposure_samples > 64 {
            return Err(("standard_camera.exposure_samples", format!("{} must be 1 to 64", self.exposure_samples)));
        }
        finite_non_negative("standard_camera.light", self.light)?;
        finite_non_negative("standard_camera.gain", self.gain)?;
        finite_non_negative("standard_camera.full_well_photons", self.full_well_photons)?;
        finite_non_negative("standard_camera.read_noise", self.read_noise)?;
        if !self.baseline_m.is_finite() {
            return Err(("standard_camera.baseline_m", format!("{} is not finite", self.baseline_m)));
        }
        Ok(())
    }

    /// The frame times of a `duration_us` run, µs: k / rate for k = 0, 1, … up to the end.
    pub fn frame_times_us(&self, duration_us: i64) -> Vec<i64> {
        if !self.enabled() {
            return Vec::new();
        }
        (0..).map(|k| (k as f64 * 1e6 / self.rate_hz).round() as i64).take_while(|&t| t <= duration_us).collect()
    }

    /// The render times of the frame at `t_us`: the middles of `exposure_samples` equal parts of
    /// the exposure centred on `t_us`.
    pub fn sample_times_us(&self, t_us: i64) -> Vec<i64> {
        let n = self.exposure_samples.max(1);
        let start = t_us as f64 - self.exposure_us as f64 / 2.0;
        (0..n).map(|i| (start + (i as f64 + 0.5) * self.exposure_us as f64 / n as f64).round() as i64).collect()
    }

    /// Frame `k` (time `t_us`) from the linear intensities rendered at
    /// [`StandardCameraConfig::sample_times_us`]: exposure mean, light and gain, noise (seeded
    /// by `seed` and `k`, so frames do not depend on one another), clamp, 8 bits; row-major
    /// `H × W × 3` (R, G, B), as `/ovc/rgb/data` stores a frame.
    pub fn expose(&self, renders: &[Vec<f32>], seed: u64, k: usize) -> Vec<u8> {
        let n = renders.len().max(1) as f64;
        let pixels = renders.first().map_or(0, Vec::len);
        let mut rng = Pcg64Mcg::seed_from_u64(seed ^ 0x57A2_DA2D ^ (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let mut out = Vec::with_capacity(3 * pixels);
        for i in 0..pixels {
            let light = renders.iter().map(|r| f64::from(r[i])).sum::<f64>() / n * self.light;
            let mut v = light * self.gain;
            if self.full_well_photons > 0.0 && light > 0.0 {
                // Shot noise of the collected light, amplified by the gain.
                let sigma = (light / self.full_well_photons).sqrt() * self.gain;
                v += sigma * rng.sample::<f64, _>(StandardNormal);
            }
            if self.read_noise > 0.0 {
                v += self.read_noise * rng.sample::<f64, _>(StandardNormal);
            }
            let byte = (v.clamp(0.0, 1.0) * 255.0).round() as u8;
            out.extend([byte; 3]);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn on(rate_hz: f64) -> StandardCameraConfig {
        StandardCameraConfig { rate_hz, ..StandardCameraConfig::default() }
    }

    #[test]
    fn times_follow_the_rate_and_the_exposure() {
        assert_eq!(on(25.0).frame_times_us(100_000), [0, 40_000, 80_000]);
        assert_eq!(on(25.0).frame_times_us(120_000), [0, 40_000, 80_000, 120_000]);
        assert!(StandardCameraConfig::default().frame_times_us(1_000_000).is_empty());
        let c = StandardCameraConfig { exposure_us: 8_000, exposure_samples: 4, ..on(25.0) };
        assert_eq!(c.sample_times_us(40_000), [37_000, 39_000, 41_000, 43_000]);
        assert_eq!(StandardCameraConfig { exposure_samples: 1, ..c }.sample_times_us(40_000), [40_000]);
    }

    #[test]
    fn exposure_averages_applies_light_and_gain_and_clamps() {
        let quiet = StandardCameraConfig { full_well_photons: 0.0, read_noise: 0.0, ..on(25.0) };
        let renders = vec![vec![0.2f32, 1.0, 0.0], vec![0.4, 0.9, 0.0]];
        // Means 0.3, 0.95, 0 → 77 (76.5 rounds up), 242 (242.25), 0.
        assert_eq!(quiet.expose(&renders, 1, 0), [77, 77, 77, 242, 242, 242, 0, 0, 0]);
        // A twentieth of the light at gain 20 is the same brightness; without noise, the same bytes.
        let dim = StandardCameraConfig { light: 0.05, gain: 20.0, ..quiet.clone() };
        assert_eq!(dim.expose(&renders, 1, 0), quiet.expose(&renders, 1, 0));
        let bright = StandardCameraConfig { gain: 2.0, ..quiet };
        assert_eq!(bright.expose(&renders, 1, 0)[3], 255);
    }

    #[test]
    fn low_light_is_noisier_at_the_same_brightness() {
        let day = on(25.0);
        let night = on(25.0).low_light();
        let flat = vec![vec![0.5f32; 20_000]];
        let stats = |c: &StandardCameraConfig| {
            let frame = c.expose(&flat, 3, 7);
            let v: Vec<f64> = frame.iter().step_by(3).map(|&b| f64::from(b) / 255.0).collect();
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
            (mean, sd)
        };
        let ((m_day, sd_day), (m_night, sd_night)) = (stats(&day), stats(&night));
        assert!((m_day - 0.5).abs() < 0.01 && (m_night - 0.5).abs() < 0.01, "{m_day} {m_night}");
        // Day: √(0.5/10 000) ⊕ 0.002 ≈ 0.0075; night: √(0.025/10 000)·20 ⊕ 0.002 ≈ 0.032.
        assert!((sd_day - 0.0075).abs() < 0.002, "{sd_day}");
        assert!((sd_night - 0.032).abs() < 0.004, "{sd_night}");
        // Reproducible per frame, different between frames.
        assert_eq!(night.expose(&flat, 3, 7), night.expose(&flat, 3, 7));
        assert_ne!(night.expose(&flat, 3, 7), night.expose(&flat, 3, 8));
    }

    #[test]
    fn bad_settings_name_their_field() {
        let bad = |c: StandardCameraConfig| c.validate().unwrap_err().0;
        assert_eq!(bad(StandardCameraConfig { rate_hz: -1.0, ..on(1.0) }), "standard_camera.rate_hz");
        assert_eq!(bad(StandardCameraConfig { exposure_us: 50_000, ..on(25.0) }), "standard_camera.exposure_us");
        assert_eq!(bad(StandardCameraConfig { exposure_samples: 0, ..on(25.0) }), "standard_camera.exposure_samples");
        assert_eq!(bad(StandardCameraConfig { gain: f64::NAN, ..on(25.0) }), "standard_camera.gain");
        assert!(StandardCameraConfig { exposure_us: -5, ..StandardCameraConfig::default() }.validate().is_ok(), "off: not checked");
    }
}
