//! `strut allan` and `strut calibrate`: a recording at rest → Allan deviation, noise terms,
//! δa_p, physical Q and R.

use std::path::{Path, PathBuf};

use clap::Args;
use strut_io::ReadOptions;
use strut_io::config::{ConfigFile, write_config_file};
use strut_kf::allan::{AdevPoint, NoiseTerm, NoiseTerms, Taus, fit_noise_terms, oadev};
use strut_kf::calibrate::{Segment, static_mean};
use strut_kf::fusion::{FusionConfig, ProcessNoise};
use strut_kf::run::Run;

use crate::common::{CliError, CmdResult, core, num, truncation};
use crate::input_args::{RosArgs, print_notes};

/// Arguments of `strut allan`.
#[derive(Debug, Args)]
pub struct AllanArgs {
    /// A recording at rest (MCAP).
    pub input: PathBuf,
    /// Strut (default `strut`).
    #[arg(long, value_name = "S", default_value = strut_io::schema::DEFAULT_STRUT)]
    pub strut: String,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Accept a truncated input with exit code 0 instead of 3.
    #[arg(long)]
    pub allow_truncated: bool,
    #[command(flatten)]
    pub ros: RosArgs,
}

/// Arguments of `strut calibrate`.
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// A recording at rest (MCAP); a moving run works if it has rest phases.
    pub input: PathBuf,
    /// Strut (default `strut`).
    #[arg(long, value_name = "S", default_value = strut_io::schema::DEFAULT_STRUT)]
    pub strut: String,
    /// Write the configuration file here (for `strut fuse --config FILE`).
    #[arg(short, long, value_name = "config.json")]
    pub output: Option<PathBuf>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Accept a truncated input with exit code 0 instead of 3.
    #[arg(long)]
    pub allow_truncated: bool,
    #[command(flatten)]
    pub ros: RosArgs,
}

fn load(path: &Path, strut: &str, ros: &RosArgs) -> Result<(Run, Option<String>), CliError> {
    let input = ros.open(path, Some(strut))?;
    let r = input.read_run_with(strut, &ReadOptions::allow_truncated())?;
    print_notes(&input);
    Ok(r)
}

/// The accelerometer with invalid samples held at the previous valid value.
fn held(run: &Run, seg: Option<Segment>) -> Vec<f64> {
    let a = &run.accel;
    let (lo, hi) = seg.map_or((0, a.len()), |s| (s.start, s.end));
    let mut last = a.accel_mps2[lo..hi]
        .iter()
        .zip(&a.valid[lo..hi])
        .find(|(x, v)| **v && x.is_finite())
        .map_or(0.0, |(x, _)| *x);
    a.accel_mps2[lo..hi]
        .iter()
        .zip(&a.valid[lo..hi])
        .map(|(&x, &v)| {
            if v && x.is_finite() {
                last = x;
            }
            last
        })
        .collect()
}

struct AllanResult {
    rate_hz: f64,
    n: usize,
    points: Vec<AdevPoint>,
    terms: NoiseTerms,
}

fn allan_of(run: &Run, path: &Path, seg: Option<Segment>) -> Result<AllanResult, CliError> {
    let dt = run.accel_period_s().ok_or_else(|| {
        CliError::data(format!(
            "{}: strut {}: fewer than two accelerometer samples",
            path.display(),
            run.strut
        ))
    })?;
    let rate_hz = 1.0 / dt;
    let a = held(run, seg);
    let points = oadev(&a, rate_hz, Taus::Octave).map_err(core("Allan deviation"))?;
    let terms = fit_noise_terms(&points, a.len()).map_err(core("Allan noise fit"))?;
    Ok(AllanResult {
        rate_hz,
        n: a.len(),
        points,
        terms,
    })
}

fn term_json(t: Option<&NoiseTerm>) -> serde_json::Value {
    t.map_or(serde_json::Value::Null, |t| {
        serde_json::json!({
            "value": t.value, "unit": t.unit, "tau_s": t.tau_s,
            "ci68": [t.ci68.0, t.ci68.1], "ci95": [t.ci95.0, t.ci95.1],
        })
    })
}

fn terms_list(t: &NoiseTerms) -> [(&'static str, Option<&NoiseTerm>); 4] {
    [
        ("quantisation Q", t.quantisation.as_ref()),
        ("velocity random walk N", t.velocity_random_walk.as_ref()),
        ("bias instability B", t.bias_instability.as_ref()),
        ("rate random walk K", t.rate_random_walk.as_ref()),
    ]
}

fn print_terms(t: &NoiseTerms) {
    for (name, term) in terms_list(t) {
        match term {
            Some(x) => println!(
                "{name:<24} {:.4e} {} (read at τ = {:.4} s; 68 % CI {:.4e}…{:.4e}, 95 % CI {:.4e}…{:.4e})",
                x.value, x.unit, x.tau_s, x.ci68.0, x.ci68.1, x.ci95.0, x.ci95.1
            ),
            None => println!("{name:<24} – (no region of that slope)"),
        }
    }
}

/// Runs `allan`.
pub fn allan(a: &AllanArgs) -> CmdResult {
    let (run, trunc) = load(&a.input, &a.strut, &a.ros)?;
    let r = allan_of(&run, &a.input, None)?;
    if a.json {
        let obj = serde_json::json!({
            "input": a.input.display().to_string(),
            "strut": run.strut,
            "rate_hz": r.rate_hz,
            "samples": r.n,
            "points": r.points.iter().map(|p| serde_json::json!({
                "tau_s": p.tau_s, "m": p.m, "adev_mps2": p.adev, "adev_err_mps2": p.adev_err, "n": p.n,
            })).collect::<Vec<_>>(),
            "terms": {
                "quantisation": term_json(r.terms.quantisation.as_ref()),
                "velocity_random_walk": term_json(r.terms.velocity_random_walk.as_ref()),
                "bias_instability": term_json(r.terms.bias_instability.as_ref()),
                "rate_random_walk": term_json(r.terms.rate_random_walk.as_ref()),
            },
            "truncated": trunc,
        });
        println!("{obj}");
    } else {
        println!(
            "Allan deviation (overlapping, octave τ) of {} strut {}: {} samples at {:.3} Hz",
            a.input.display(),
            run.strut,
            r.n,
            r.rate_hz
        );
        println!(
            "{:>12} {:>14} {:>14} {:>10}",
            "tau (s)", "adev (m/s²)", "± 1σ (m/s²)", "n"
        );
        for p in &r.points {
            println!(
                "{:>12.5} {:>14.5e} {:>14.3e} {:>10}",
                p.tau_s, p.adev, p.adev_err, p.n
            );
        }
        println!();
        print_terms(&r.terms);
    }
    Ok(truncation(trunc, a.allow_truncated))
}

/// Runs `calibrate`.
#[allow(clippy::too_many_lines)] // steps, then the report
pub fn calibrate(a: &CalibrateArgs) -> CmdResult {
    let (run, trunc) = load(&a.input, &a.strut, &a.ros)?;
    let segs = strut_eval::rest_segments(&run, 0.05, 1e-6, 100);
    if segs.is_empty() {
        return Err(CliError::data(format!(
            "{}: strut {}: no segment at rest (encoder still within 1 µm for ±50 ms, ≥ 100 samples): record the rig standing still",
            a.input.display(),
            run.strut
        )));
    }
    let all = held(&run, None);
    let bias = static_mean(&all, &segs).map_err(core("static mean (δa_p)"))?;
    let longest = segs.iter().copied().max_by_key(Segment::len);
    let r = allan_of(&run, &a.input, longest)?;
    let (noise, noise_note) = match ProcessNoise::from_noise_terms(&r.terms) {
        Ok(n) => (n, "from the Allan noise terms N and K (or B)".to_owned()),
        Err(strut_kf::Error::NotFound { .. }) if r.terms.velocity_random_walk.is_some() => {
            // As strut_eval::process_noise_from_static: bound the bias drift by the last point.
            let last = r
                .points
                .last()
                .ok_or_else(|| CliError::data("Allan deviation: no points"))?;
            let n = r.terms.velocity_random_walk.map_or(0.0, |t| t.value);
            let k = last.adev * (3.0 / last.tau_s).sqrt();
            (
                ProcessNoise::Physical {
                    accel_white_psd_m2ps3: n * n,
                    bias_rw_psd_m2ps5: k * k,
                },
                format!(
                    "N from the Allan curve; no bias term on it, so K bounded by its last point (τ = {:.3} s)",
                    last.tau_s
                ),
            )
        }
        Err(e) => return Err(core("process noise from the Allan terms")(e)),
    };
    let step = run.encoder_step_m();
    let from_meta = run.meta("encoder.step_m").is_some();
    let mut cfg = FusionConfig::<f64>::paper();
    cfg.process_noise = noise;
    if let Some(s) = step {
        cfg.r_encoder_m2 = s * s / 12.0;
    }
    cfg.validate().map_err(core("calibrated configuration"))?;
    let r_note = match step {
        Some(s) if from_meta => format!("step {s:.4e} m (metadata encoder.step_m), R = step²/12"),
        Some(s) => format!("step {s:.4e} m (smallest position difference), R = step²/12"),
        None => "no encoder step found: the paper's R".to_owned(),
    };
    let file = ConfigFile {
        fusion: cfg,
        accel_offset_mps2: Some(bias.value),
        notes: vec![
            format!(
                "strut calibrate {} --strut {}",
                a.input.display(),
                run.strut
            ),
            format!(
                "accel_offset_mps2: mean at rest over {} samples in {} segments, ± {:.3e} m/s² (1σ)",
                bias.dof + 1,
                segs.len(),
                bias.std_unc
            ),
            format!("process noise: {noise_note}"),
            format!("r_encoder_m2: {r_note}"),
        ],
        encoder_latency_s: run.encoder_latency_meta_s(),
        calibration: None,
    };
    if let Some(out) = &a.output {
        write_config_file(out, &file)?;
    }
    let (wpsd, kpsd) = match noise {
        ProcessNoise::Physical {
            accel_white_psd_m2ps3,
            bias_rw_psd_m2ps5,
        } => (accel_white_psd_m2ps3, bias_rw_psd_m2ps5),
        ProcessNoise::Paper { .. } => (f64::NAN, f64::NAN),
    };
    if a.json {
        let obj = serde_json::json!({
            "input": a.input.display().to_string(),
            "strut": run.strut,
            "rest_segments": segs.len(),
            "rest_samples": bias.dof + 1,
            "accel_offset_mps2": bias.value,
            "accel_offset_std_unc_mps2": bias.std_unc,
            "accel_white_psd_m2ps3": num(wpsd),
            "bias_rw_psd_m2ps5": num(kpsd),
            "encoder_step_m": step,
            "r_encoder_m2": cfg.r_encoder_m2,
            "terms": {
                "velocity_random_walk": term_json(r.terms.velocity_random_walk.as_ref()),
                "bias_instability": term_json(r.terms.bias_instability.as_ref()),
                "rate_random_walk": term_json(r.terms.rate_random_walk.as_ref()),
            },
            "config_file": a.output.as_ref().map(|p| p.display().to_string()),
            "truncated": trunc,
        });
        println!("{obj}");
    } else {
        println!(
            "calibration of {} strut {} ({} samples at rest in {} segments, {:.3} Hz)",
            a.input.display(),
            run.strut,
            bias.dof + 1,
            segs.len(),
            r.rate_hz
        );
        println!(
            "δa_p (offset at rest):   {:.6e} m/s² ± {:.2e} (1σ)",
            bias.value, bias.std_unc
        );
        print_terms(&r.terms);
        println!(
            "Q (physical):            accel white PSD {wpsd:.4e} m²/s³, bias RW PSD {kpsd:.4e} m²/s⁵ ({noise_note})"
        );
        println!(
            "R:                       {:.4e} m² (σ {:.3} µm; {r_note})",
            cfg.r_encoder_m2,
            cfg.r_encoder_m2.sqrt() * 1e6
        );
        match &a.output {
            Some(p) => println!(
                "wrote {} (use: strut fuse RUN.mcap --config {})",
                p.display(),
                p.display()
            ),
            None => println!("(pass -o config.json to write it for `strut fuse --config`)"),
        }
    }
    Ok(truncation(trunc, a.allow_truncated))
}
