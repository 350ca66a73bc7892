//! `strut allan` and `strut calibrate` (and `strut_kf.calibrate_file`): a recording at rest →
//! the Allan deviation and its noise terms, δa_p, the physical `Q` and the encoder's `R`, as a
//! configuration file and one JSON report. The analysis is the core's
//! ([`strut_kf::strut::analysis`]); this module names it, writes the file's notes and builds the
//! report, once for both front ends.

use serde_json::{Value, json};
use strut_kf::sensor::allan::{NoiseTerm, NoiseTerms};
use strut_kf::strut::analysis::{
    AllanSummary, NoiseSource, RestCalibration, allan_of, calibrate_at_rest,
};
use strut_kf::strut::fusion::ProcessNoise;
use strut_kf::strut::run::Run;

use super::{AppError, json_num};
use crate::config::ConfigFile;

/// The noise terms with their names, in the order reports print them.
pub fn named_terms(t: &NoiseTerms) -> [(&'static str, &'static str, Option<&NoiseTerm>); 4] {
    [
        ("quantisation", "quantisation Q", t.quantisation.as_ref()),
        (
            "velocity_random_walk",
            "velocity random walk N",
            t.velocity_random_walk.as_ref(),
        ),
        (
            "bias_instability",
            "bias instability B",
            t.bias_instability.as_ref(),
        ),
        (
            "rate_random_walk",
            "rate random walk K",
            t.rate_random_walk.as_ref(),
        ),
    ]
}

/// One noise term as JSON (`null` when the curve has no region of its slope).
pub fn term_json(t: Option<&NoiseTerm>) -> Value {
    t.map_or(Value::Null, |t| {
        json!({
            "value": t.value, "unit": t.unit, "tau_s": t.tau_s,
            "ci68": [t.ci68.0, t.ci68.1], "ci95": [t.ci95.0, t.ci95.1],
        })
    })
}

/// The Allan deviation of the whole accelerometer stream (`strut allan`).
///
/// # Errors
/// [`AppError::TooShort`] with fewer than two samples; the analysis's errors.
pub fn allan_run(run: &Run, source: &str) -> Result<AllanSummary, AppError> {
    if run.accel.len() < 2 {
        return Err(AppError::TooShort(format!(
            "{source}: strut {}: fewer than two accelerometer samples",
            run.strut
        )));
    }
    allan_of(run, None).map_err(|error| AppError::Core {
        during: "Allan deviation",
        error,
    })
}

/// The report of `strut allan --json`.
pub fn allan_json(source: &str, strut: &str, a: &AllanSummary, truncated: Option<&str>) -> Value {
    let terms: serde_json::Map<String, Value> = named_terms(&a.terms)
        .iter()
        .map(|(key, _, t)| ((*key).to_owned(), term_json(*t)))
        .collect();
    json!({
        "input": source,
        "strut": strut,
        "rate_hz": a.rate_hz,
        "samples": a.samples,
        "points": a.points.iter().map(|p| json!({
            "tau_s": p.tau_s, "m": p.m, "adev_mps2": p.adev, "adev_err_mps2": p.adev_err, "n": p.n,
        })).collect::<Vec<_>>(),
        "terms": terms,
        "terms_from_points": a.points_used,
        "truncated": truncated,
    })
}

/// What `strut calibrate` found and the configuration file it writes.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibrated {
    /// The core's analysis.
    pub rest: RestCalibration,
    /// The configuration file (the paper's filter with this `Q`, `R` and δa_p; its notes say
    /// where each came from).
    pub file: ConfigFile,
    /// Where `Q` came from, in words.
    pub noise_note: String,
    /// Where `R` came from, in words.
    pub r_note: String,
}

/// Calibration at rest of `run` ([`calibrate_at_rest`]), `source` naming it in the notes.
///
/// # Errors
/// [`AppError::Core`] without a segment at rest (the message says how to record one), or when
/// the Allan analysis fails.
pub fn calibrate_run(run: &Run, source: &str) -> Result<Calibrated, AppError> {
    let rest = calibrate_at_rest(run).map_err(|error| match error {
        strut_kf::Error::NotFound { what } => {
            AppError::TooShort(format!("{source}: strut {}: no {what}", run.strut))
        }
        error => AppError::Core {
            during: "calibration at rest",
            error,
        },
    })?;
    let noise_note = match rest.noise_source {
        NoiseSource::AllanTerms => "from the Allan noise terms N and K (or B)".to_owned(),
        NoiseSource::BoundedByLastPoint { tau_s } => format!(
            "N from the Allan curve; no bias term on it, so K bounded by its last point (τ = {tau_s:.3} s)"
        ),
    };
    let r_note = match rest.encoder_step_m {
        Some(s) if rest.step_from_metadata => {
            format!("step {s:.4e} m (metadata encoder.step_m), R = step²/12")
        }
        Some(s) => format!("step {s:.4e} m (smallest position difference), R = step²/12"),
        None => "no encoder step found: the paper's R".to_owned(),
    };
    let file = ConfigFile {
        fusion: rest.config,
        accel_offset_mps2: Some(rest.offset.value),
        notes: vec![
            format!("strut calibrate {source} --strut {}", run.strut),
            format!(
                "accel_offset_mps2: mean at rest over {} samples in {} segments, ± {:.3e} m/s² (1σ)",
                rest.offset.dof + 1,
                rest.segments.len(),
                rest.offset.std_unc
            ),
            format!("process noise: {noise_note}"),
            format!("r_encoder_m2: {r_note}"),
        ],
        encoder_latency_s: run.encoder_latency_meta_s(),
        calibration: None,
    };
    Ok(Calibrated {
        rest,
        file,
        noise_note,
        r_note,
    })
}

impl Calibrated {
    /// The physical `Q`'s two PSDs, (m²/s³, m²/s⁵); NaN for the paper's `Q` (never produced).
    pub fn psds(&self) -> (f64, f64) {
        match self.rest.process_noise {
            ProcessNoise::Physical {
                accel_white_psd_m2ps3,
                bias_rw_psd_m2ps5,
            } => (accel_white_psd_m2ps3, bias_rw_psd_m2ps5),
            ProcessNoise::Paper { .. } => (f64::NAN, f64::NAN),
        }
    }

    /// The report of `strut calibrate --json`: `source` names the input, `config_file` the
    /// file written (if any), `truncated` where a truncated input broke.
    pub fn to_json(
        &self,
        source: &str,
        strut: &str,
        config_file: Option<&str>,
        truncated: Option<&str>,
    ) -> Value {
        let (wpsd, kpsd) = self.psds();
        let t = &self.rest.allan.terms;
        json!({
            "input": source,
            "strut": strut,
            "rest_segments": self.rest.segments.len(),
            "rest_samples": self.rest.offset.dof + 1,
            "accel_offset_mps2": self.rest.offset.value,
            "accel_offset_std_unc_mps2": self.rest.offset.std_unc,
            "accel_white_psd_m2ps3": json_num(wpsd),
            "bias_rw_psd_m2ps5": json_num(kpsd),
            "encoder_step_m": self.rest.encoder_step_m,
            "r_encoder_m2": self.rest.config.r_encoder_m2,
            "terms": {
                "velocity_random_walk": term_json(t.velocity_random_walk.as_ref()),
                "bias_instability": term_json(t.bias_instability.as_ref()),
                "rate_random_walk": term_json(t.rate_random_walk.as_ref()),
            },
            "config_file": config_file,
            "truncated": truncated,
        })
    }
}
