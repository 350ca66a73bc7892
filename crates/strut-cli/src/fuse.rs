//! `strut fuse`: a run through the fusion filter, streaming (bounded memory) or, with
//! `--smooth`, whole in memory with RTS smoothing.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use strut_io::config::{ConfigFile, config_to_json, read_config_file};
use strut_io::{Event, ReadOptions, RunWriter};
use strut_kf::driver::{Output, RunDriver};
use strut_kf::fusion::{FusionConfig, FusionCounters, ProcessNoise, flags};
use strut_kf::metrics::{ErrorStats, ReferenceComparator, compare_to_reference};
use strut_kf::offline::{FuseOptions, fuse_run};
use strut_kf::run::Run;
use strut_kf::tune::{Objective, TuneOptions, tune};

use crate::WriteArgs;
use crate::common::{
    CliError, CmdResult, EstimateEncoder, core, estimate_layout, num, progress, stats_json,
    truncation, writer_options,
};

/// Largest reference gap interpolated across (as the paper's evaluation, strut-eval).
const MAX_GAP_NS: u64 = strut_eval::REFERENCE_MAX_GAP_NS;
/// Estimates the streaming comparators hold while waiting for the next reference sample.
const PENDING: usize = 8192;

/// Arguments of `strut fuse`.
#[derive(Debug, Args)]
pub struct FuseArgs {
    /// The run to fuse (MCAP).
    pub input: PathBuf,
    /// Output MCAP: the input's streams of the strut plus `/S/estimate` (never the input
    /// itself).
    #[arg(short, long, value_name = "OUT.mcap")]
    pub output: PathBuf,
    /// Strut to fuse (default: `strut`, or the file's only strut).
    #[arg(long, value_name = "S")]
    pub strut: Option<String>,
    /// Filter configuration: `paper` (the paper's Q, R, P0), `best` (tuned on this run: a
    /// physical Q model with drive compliance, Q/R/compliance tuned by Nelder–Mead against the
    /// run's reference if it has one, else by maximum innovation likelihood — this reads the
    /// whole run into memory and runs the filter a few hundred times), or a JSON file of
    /// `strut calibrate -o` (schema in docs/cli.md).
    #[arg(long, default_value = "paper", value_name = "paper|best|FILE.json")]
    pub config: String,
    /// RTS-smooth the estimates (offline). Reads the whole run into memory (about 200 bytes
    /// per accelerometer sample on top of the samples); without it `fuse` streams with
    /// bounded memory.
    #[arg(long)]
    pub smooth: bool,
    /// Print the report as one JSON object on stdout (for scripts).
    #[arg(long)]
    pub json: bool,
    /// Encoder latency to remove from the encoder's timestamps, s.
    #[arg(long, default_value_t = 0.0, value_name = "L")]
    pub latency_s: f64,
    /// Accept a truncated input (use its intact part) with exit code 0 instead of 3.
    #[arg(long)]
    pub allow_truncated: bool,
    /// Write every N-th estimate to `/S/estimate` (and every estimate flagged gated, dropout,
    /// invalid or out of order); the accuracy is computed on all of them. For high rates:
    /// the one-message-per-estimate JSON topic is most of the cost of `fuse`.
    #[arg(long, default_value_t = 1, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub estimate_every: u64,
    /// Estimates per `/S/estimate_block` message (0 = one estimate a message on
    /// `/S/estimate`). Default: blocks of 1000 when the accelerometer runs above 2 kHz, with
    /// a decimated `/S/estimate` of about 100 Hz for plotting; else one a message.
    #[arg(long, value_name = "N")]
    pub estimate_block: Option<usize>,
    #[command(flatten)]
    pub write: WriteArgs,
}

/// What a fusion pass reports.
#[derive(Debug, Default)]
struct Report {
    strut: String,
    accel: u64,
    encoder: u64,
    reference: u64,
    truth: u64,
    duplicates: u64,
    counters: FusionCounters,
    mean_nis: f64,
    log_likelihood: f64,
    position: Option<ErrorStats>,
    velocity: Option<ErrorStats>,
    comparator_overflow: usize,
    messages: u64,
    truncated: Option<String>,
    error: Option<String>,
}

fn describe(c: &FusionConfig<f64>) -> String {
    let q = match c.process_noise {
        ProcessNoise::Paper { q0_m2ps4 } => format!("paper Q(0) = {q0_m2ps4:.4e} m²/s⁴"),
        ProcessNoise::Physical {
            accel_white_psd,
            bias_rw_psd,
        } => format!(
            "physical Q: accel white PSD {accel_white_psd:.4e} m²/s³, bias RW PSD {bias_rw_psd:.4e} m²/s⁵"
        ),
    };
    format!(
        "{q}, R = {:.4e} m² (σ {:.3} µm), compliance {:.4e} s², τ {:.1} ms, gate {}",
        c.r_encoder_m2,
        c.r_encoder_m2.sqrt() * 1e6,
        c.compliance_s2,
        c.compliance_tau_s * 1e3,
        c.gate_chi2
            .map_or_else(|| "none".to_owned(), |g| format!("χ² {g}"))
    )
}

/// The step of the encoder, m: from the metadata `encoder.step_m`, else the smallest nonzero
/// difference of its valid positions.
pub fn encoder_step_m(run: &Run) -> Option<f64> {
    if let Some(s) = run
        .meta("encoder.step_m")
        .and_then(|v| v.parse::<f64>().ok())
        && s.is_finite()
        && s > 0.0
    {
        return Some(s);
    }
    let e = &run.encoder;
    let mut prev: Option<f64> = None;
    let mut best = f64::INFINITY;
    for (p, v) in e.position_m.iter().zip(&e.valid) {
        if !*v || !p.is_finite() {
            continue;
        }
        if let Some(q) = prev {
            let d = (p - q).abs();
            // Below a nanometre is float noise of a quantised position, not a step.
            if d > 1e-9 && d < best {
                best = d;
            }
        }
        prev = Some(*p);
    }
    best.is_finite().then_some(best)
}

/// Median accelerometer interval, s.
pub fn accel_dt_s(run: &Run) -> Option<f64> {
    let t = &run.accel.t_ns;
    let mut d: Vec<u64> = t
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|&d| d > 0)
        .collect();
    if d.is_empty() {
        return None;
    }
    let mid = d.len() / 2;
    let (_, m, _) = d.select_nth_unstable(mid);
    Some(*m as f64 * 1e-9)
}

fn read_whole(a: &FuseArgs, strut: &str) -> Result<(Run, Option<String>), CliError> {
    let (run, trunc) = strut_io::read_run_with(&a.input, strut, &ReadOptions::allow_truncated())?;
    Ok((run, trunc.map(|e| e.to_string())))
}

/// `--config best`: physical model + compliance, tuned on the run.
fn best_config(run: &Run, a: &FuseArgs) -> Result<FusionConfig<f64>, CliError> {
    let dt = accel_dt_s(run).ok_or_else(|| {
        CliError::data(format!(
            "{}: strut {}: too few accelerometer samples to tune on",
            a.input.display(),
            run.strut
        ))
    })?;
    let mut base = FusionConfig::<f64>::paper();
    // The paper's σ_a = 0.3 m/s² as white noise of PSD σ²·dt; a slow bias random walk.
    base.process_noise = ProcessNoise::Physical {
        accel_white_psd: 0.09 * dt,
        bias_rw_psd: 1e-6,
    };
    if let Some(step) = encoder_step_m(run) {
        base.r_encoder_m2 = step * step / 12.0;
    }
    base.compliance_s2 = 1e-4;
    base.compliance_tau_s = 0.005;
    let has_ref = run
        .reference
        .as_ref()
        .is_some_and(|r| r.valid.iter().any(|v| *v));
    let objective = if has_ref {
        Objective::MinReferenceError {
            max_gap_s: MAX_GAP_NS as f64 * 1e-9,
        }
    } else {
        Objective::MaxLikelihood
    };
    let opts = TuneOptions {
        objective,
        fuse: FuseOptions {
            smooth: a.smooth,
            encoder_latency_s: a.latency_s,
        },
        ..TuneOptions::default()
    };
    let r = tune(run, &base, &opts).map_err(core("tuning (--config best)"))?;
    if !a.json {
        eprintln!(
            "tuned by {} in {} passes{}: {}",
            if has_ref {
                "minimum RMS error against the reference"
            } else {
                "maximum innovation likelihood (no reference in the run)"
            },
            r.evaluations,
            if r.converged { "" } else { " (budget spent)" },
            describe(&r.config)
        );
    }
    Ok(r.config)
}

/// Runs `fuse`.
pub fn run(a: &FuseArgs) -> CmdResult {
    if !(a.latency_s.is_finite() && a.latency_s >= 0.0) {
        return Err(CliError::usage(format!(
            "--latency-s must be a finite number >= 0, got {}",
            a.latency_s
        )));
    }
    if same_file(&a.input, &a.output) {
        return Err(CliError::usage(format!(
            "{}: the output would overwrite the input; choose another -o",
            a.output.display()
        )));
    }
    let strut = match &a.strut {
        Some(s) => s.clone(),
        None => default_strut(&a.input)?,
    };
    let mut whole: Option<(Run, Option<String>)> = None;
    let (cfg, offset, label) = match a.config.as_str() {
        "paper" => (FusionConfig::paper(), 0.0, "paper".to_owned()),
        "best" => {
            let (run, t) = read_whole(a, &strut)?;
            let cfg = best_config(&run, a)?;
            whole = Some((run, t));
            (cfg, 0.0, "best (tuned on this run)".to_owned())
        }
        file => {
            let ConfigFile {
                fusion,
                accel_offset_mps2,
                ..
            } = read_config_file(file)?;
            (fusion, accel_offset_mps2.unwrap_or(0.0), file.to_owned())
        }
    };
    let t0 = Instant::now();
    let report = if a.smooth {
        let (run, trunc) = match whole {
            Some(w) => w,
            None => read_whole(a, &strut)?,
        };
        smooth(a, run, trunc, &cfg, offset, &label)?
    } else {
        drop(whole);
        stream(a, &strut, &cfg, offset, &label)?
    };
    let elapsed = t0.elapsed().as_secs_f64();
    print_report(a, &report, &cfg, &label, offset, elapsed);
    if let Some(e) = &report.error {
        return Err(CliError::data(format!(
            "{e}\n(the {} samples before it were fused and written to {})",
            report.accel,
            a.output.display()
        )));
    }
    Ok(truncation(report.truncated.clone(), a.allow_truncated))
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// `strut` when the file has it, else the file's only strut.
fn default_strut(path: &Path) -> Result<String, CliError> {
    let default = strut_io::schema::DEFAULT_STRUT;
    // The strut list comes from the first records; a one-event peek is enough.
    match strut_io::events(path, default, &ReadOptions::allow_truncated()) {
        Ok(mut ev) => match ev.next() {
            Some(Err(strut_io::IoError::StrutNotFound { available, .. }))
                if available.len() == 1 =>
            {
                Ok(available[0].clone())
            }
            Some(Err(e)) => Err(e.into()),
            _ => Ok(default.to_owned()),
        },
        Err(strut_io::IoError::StrutNotFound { available, .. }) if available.len() == 1 => {
            Ok(available[0].clone())
        }
        Err(e) => Err(e.into()),
    }
}

fn fuse_metadata(
    w: &mut RunWriter,
    meta: &[(String, String)],
    a: &FuseArgs,
    cfg: &FusionConfig<f64>,
    label: &str,
    offset: f64,
) -> Result<(), CliError> {
    let mut seen = std::collections::HashSet::new();
    for (k, v) in meta {
        if k.starts_with("fuse.") || !seen.insert(k.as_str()) {
            continue;
        }
        w.set_metadata(k, v)?;
    }
    w.set_metadata("fuse.input", &a.input.display().to_string())?;
    w.set_metadata("fuse.config", label)?;
    w.set_metadata("fuse.config_json", &config_to_json(cfg))?;
    w.set_metadata("fuse.smooth", if a.smooth { "true" } else { "false" })?;
    w.set_metadata("fuse.accel_offset_mps2", &format!("{offset:?}"))?;
    w.set_metadata("fuse.encoder_latency_s", &format!("{:?}", a.latency_s))?;
    w.set_metadata("fuse.flags", &crate::common::FLAG_NAMES.join(","))?;
    w.set_metadata("fuse.estimate_every", &a.estimate_every.to_string())?;
    Ok(())
}

/// The streaming state of one pass.
struct Pass<'a> {
    strut: &'a str,
    w: RunWriter,
    driver: RunDriver<f64>,
    enc: EstimateEncoder,
    pos: Box<ReferenceComparator<PENDING>>,
    vel: Box<ReferenceComparator<PENDING>>,
    ref_q: VecDeque<(u64, f64, bool)>,
    truth_q: VecDeque<(u64, f64)>,
    every: u64,
    k: u64,
}

impl Pass<'_> {
    fn output(&mut self, o: Option<Output<f64>>) -> Result<(), CliError> {
        let Some(o) = o else { return Ok(()) };
        let t = o.estimate.t_ns;
        // Reference samples up to the estimate's time first (the comparator's order).
        while let Some(&(tr, v, ok)) = self.ref_q.front() {
            if tr > t {
                break;
            }
            self.pos.push_reference(tr, v, ok);
            self.ref_q.pop_front();
        }
        while let Some(&(tr, v)) = self.truth_q.front() {
            if tr > t {
                break;
            }
            self.vel.push_reference(tr, v, true);
            self.truth_q.pop_front();
        }
        self.pos.push_estimate(t, o.estimate.position_m);
        self.vel.push_estimate(t, o.estimate.velocity_mps);
        let k = self.k;
        self.k += 1;
        let events = flags::GATED
            | flags::DROPOUT
            | flags::ACCEL_INVALID
            | flags::ENCODER_INVALID
            | flags::OUT_OF_ORDER;
        if k.is_multiple_of(self.every) || o.estimate.flags & events != 0 {
            let s = self.enc.sample(&o.estimate, o.fix.as_ref());
            self.w.write_estimate(self.strut, t, s)?;
        }
        Ok(())
    }

    fn flush_refs(&mut self) {
        for (t, v, ok) in self.ref_q.drain(..) {
            self.pos.push_reference(t, v, ok);
        }
        for (t, v) in self.truth_q.drain(..) {
            self.vel.push_reference(t, v, true);
        }
    }
}

/// Streams the file: events → driver → writer, never holding the run.
#[allow(clippy::too_many_lines)] // one event loop
fn stream(
    a: &FuseArgs,
    strut: &str,
    cfg: &FusionConfig<f64>,
    offset: f64,
    label: &str,
) -> Result<Report, CliError> {
    // Decompression and decoding on a second thread (compression on a third).
    let mut ev = strut_io::events(
        &a.input,
        strut,
        &ReadOptions::allow_truncated().background(true),
    )?;
    // Look ahead to the second accelerometer sample for the rate (the output's layout).
    let mut head: Vec<Event> = Vec::new();
    let mut accel_seen = Vec::new();
    let mut first_err = None;
    while accel_seen.len() < 2 && head.len() < 100_000 {
        match ev.next() {
            Some(Ok(e)) => {
                if let Event::Accel { t_ns, .. } = &e {
                    accel_seen.push(*t_ns);
                }
                head.push(e);
            }
            Some(Err(e)) => {
                first_err = Some(e);
                break;
            }
            None => break,
        }
    }
    if head.is_empty()
        && let Some(e) = first_err
    {
        return Err(e.into());
    }
    let rate = match accel_seen.as_slice() {
        [a0, a1, ..] if a1 > a0 => Some(1e9 / (a1 - a0) as f64),
        _ => None,
    };
    let opts = writer_options(a.write.compression.into(), a.write.block, rate)
        .estimate_layout(estimate_layout(a.estimate_block, rate, a.estimate_every));
    let mut w = RunWriter::create(&a.output, &opts)?;
    w.add_strut(strut)?;
    fuse_metadata(&mut w, &ev.metadata(), a, cfg, label, offset)?;
    let latency_ns = (a.latency_s * 1e9).round() as u64;
    let driver = RunDriver::new(*cfg)
        .map_err(core("fusion configuration"))?
        .with_latency_ns(latency_ns);
    let mut p = Pass {
        strut,
        w,
        driver,
        enc: EstimateEncoder::default(),
        pos: Box::new(ReferenceComparator::new(MAX_GAP_NS)),
        vel: Box::new(ReferenceComparator::new(MAX_GAP_NS)),
        ref_q: VecDeque::new(),
        truth_q: VecDeque::new(),
        every: a.estimate_every,
        k: 0,
    };
    let mut rep = Report {
        strut: strut.to_owned(),
        ..Report::default()
    };
    let pb = progress(&format!("fusing {}", a.input.display()));
    let mut last_accel: Option<u64> = None;
    let mut error = first_err.map(|e| e.to_string());
    let mut items = head.into_iter().map(Ok).chain(std::iter::from_fn(|| {
        if error.is_some() { None } else { ev.next() }
    }));
    let mut stream_err = None;
    loop {
        let e = match items.next() {
            Some(Ok(e)) => e,
            Some(Err(e)) => {
                stream_err = Some(e.to_string());
                break;
            }
            None => break,
        };
        match e {
            Event::Accel { t_ns, sample } => {
                rep.accel += 1;
                if rep.accel.is_multiple_of(1 << 16) {
                    pb.set_position(rep.accel);
                }
                if last_accel == Some(t_ns) {
                    rep.duplicates += 1;
                }
                last_accel = Some(t_ns);
                p.w.write_accel(strut, t_ns, &sample)?;
                let o = p
                    .driver
                    .accel(t_ns, sample.accel_mps2 - offset, sample.valid, &mut ());
                p.output(o)?;
            }
            Event::Encoder { t_ns, sample } => {
                rep.encoder += 1;
                p.w.write_encoder(strut, t_ns, &sample)?;
                let o = p
                    .driver
                    .encoder(t_ns, sample.position_m, sample.valid, &mut ());
                p.output(o)?;
            }
            Event::Reference { t_ns, sample } => {
                rep.reference += 1;
                p.w.write_reference(strut, t_ns, &sample)?;
                p.ref_q.push_back((t_ns, sample.position_m, sample.valid));
            }
            Event::Truth { t_ns, sample } => {
                rep.truth += 1;
                p.w.write_truth(strut, t_ns, &sample)?;
                p.truth_q.push_back((t_ns, sample.velocity_mps));
            }
            _ => {}
        }
    }
    drop(items);
    let last = p.driver.finish();
    p.output(last)?;
    p.flush_refs();
    pb.finish_and_clear();
    rep.error = error.take().or(stream_err);
    rep.truncated = ev.truncated().map(ToString::to_string);
    rep.counters = *p.driver.filter().counters();
    rep.mean_nis = p.driver.mean_nis();
    rep.log_likelihood = p.driver.log_likelihood();
    if rep.reference > 0 {
        rep.position = p.pos.finish().ok();
    }
    if rep.truth > 0 {
        rep.velocity = p.vel.finish().ok();
    }
    // A comparator without a single reference sample compares nothing; its backlog is not a
    // shortfall worth a note (the velocity one in every file without truth).
    rep.comparator_overflow = if rep.reference > 0 {
        p.pos.overflowed()
    } else {
        0
    } + if rep.truth > 0 { p.vel.overflowed() } else { 0 };
    let stats = p.w.finish()?;
    rep.messages = stats.messages;
    Ok(rep)
}

/// The whole run in memory, forward filter + RTS smoother.
fn smooth(
    a: &FuseArgs,
    mut run: Run,
    truncated: Option<String>,
    cfg: &FusionConfig<f64>,
    offset: f64,
    label: &str,
) -> Result<Report, CliError> {
    let mut pre = run.clone();
    for x in &mut pre.accel.accel_mps2 {
        *x -= offset;
    }
    let fused = fuse_run(
        &pre,
        cfg,
        &FuseOptions {
            smooth: true,
            encoder_latency_s: a.latency_s,
        },
    )
    .map_err(core("fusion with smoothing"))?;
    drop(pre);
    let es = fused.smoothed.as_deref().unwrap_or(&fused.estimates);
    let mut enc = EstimateEncoder::default();
    let estimates: Vec<(u64, strut_io::EstimateSample)> = es
        .iter()
        .zip(&fused.fixes)
        .map(|(e, f)| (e.t_ns, enc.sample(e, f.as_ref()).clone()))
        .collect();
    let t: Vec<u64> = es.iter().map(|e| e.t_ns).collect();
    let mut rep = Report {
        strut: run.strut.clone(),
        accel: run.accel.len() as u64,
        encoder: run.encoder.len() as u64,
        reference: run.reference.as_ref().map_or(0, |r| r.len() as u64),
        truth: run.truth.as_ref().map_or(0, |r| r.t_ns.len() as u64),
        duplicates: run.accel.t_ns.windows(2).filter(|w| w[0] == w[1]).count() as u64,
        counters: fused.counters,
        mean_nis: fused.mean_nis,
        log_likelihood: fused.log_likelihood,
        truncated,
        ..Report::default()
    };
    if let Some(r) = run.reference.as_ref().filter(|r| !r.is_empty()) {
        let p: Vec<f64> = es.iter().map(|e| e.position_m).collect();
        rep.position =
            compare_to_reference(&t, &p, &r.t_ns, &r.position_m, Some(&r.valid), MAX_GAP_NS).ok();
    }
    if let Some(tr) = run.truth.as_ref().filter(|r| !r.t_ns.is_empty()) {
        let v: Vec<f64> = es.iter().map(|e| e.velocity_mps).collect();
        rep.velocity =
            compare_to_reference(&t, &v, &tr.t_ns, &tr.velocity_mps, None, MAX_GAP_NS).ok();
    }
    let rate = accel_dt_s(&run).map(|d| 1.0 / d);
    let opts = writer_options(a.write.compression.into(), a.write.block, rate)
        .estimate_layout(estimate_layout(a.estimate_block, rate, 1));
    let mut w = RunWriter::create(&a.output, &opts)?;
    w.add_strut(&run.strut)?;
    let meta = std::mem::take(&mut run.metadata);
    fuse_metadata(&mut w, &meta, a, cfg, label, offset)?;
    w.write_run_with_estimates(&run, &estimates)?;
    rep.messages = w.finish()?.messages;
    Ok(rep)
}

#[allow(clippy::too_many_lines)] // the JSON object and the text report
fn print_report(
    a: &FuseArgs,
    r: &Report,
    cfg: &FusionConfig<f64>,
    label: &str,
    offset: f64,
    elapsed_s: f64,
) {
    let rate = r.accel as f64 / elapsed_s.max(1e-9);
    let c = &r.counters;
    if a.json {
        let obj = serde_json::json!({
            "input": a.input.display().to_string(),
            "output": a.output.display().to_string(),
            "strut": r.strut,
            "config": label,
            "config_values": serde_json::from_str::<serde_json::Value>(&config_to_json(cfg)).unwrap_or_default(),
            "accel_offset_mps2": offset,
            "smooth": a.smooth,
            "samples": {
                "accel": r.accel,
                "encoder": r.encoder,
                "reference": r.reference,
                "truth": r.truth,
                "duplicate_accel_times": r.duplicates,
            },
            "counters": {
                "accel_samples": c.accel_samples,
                "accel_invalid": c.accel_invalid,
                "fixes": c.fixes,
                "gated": c.gated,
                "encoder_invalid": c.encoder_invalid,
                "out_of_order": c.out_of_order,
            },
            "nis_mean": num(r.mean_nis),
            "log_likelihood": num(r.log_likelihood),
            "accuracy": {
                "position_mm": r.position.as_ref().map(stats_json),
                "velocity_mmps": r.velocity.as_ref().map(stats_json),
            },
            "messages_written": r.messages,
            "truncated": r.truncated,
            "error": r.error,
            "elapsed_s": elapsed_s,
            "accel_samples_per_s": rate,
        });
        println!("{obj}");
        return;
    }
    println!(
        "{} → {} (strut {}, {})",
        a.input.display(),
        a.output.display(),
        r.strut,
        if a.smooth {
            "RTS-smoothed, in memory"
        } else {
            "forward, streaming"
        }
    );
    println!("config: {label}: {}", describe(cfg));
    if offset != 0.0 {
        println!("pre-correction: {offset:.6} m/s² subtracted from the accelerometer");
    }
    println!(
        "samples: {} accelerometer, {} encoder, {} reference, {} truth",
        r.accel, r.encoder, r.reference, r.truth
    );
    if r.duplicates > 0 {
        println!(
            "note: {} accelerometer samples share a timestamp with the one before (kept, in file order)",
            r.duplicates
        );
    }
    if r.position.is_some() || r.velocity.is_some() {
        println!();
        println!("| error | n | mean | STD | RMS | max |");
        println!("|---|---|---|---|---|---|");
        let row = |name: &str, s: &ErrorStats| {
            println!(
                "| {name} | {} | {:.4} | {:.4} | {:.4} | {:.4} |",
                s.n,
                s.mean * 1e3,
                s.std * 1e3,
                s.rms * 1e3,
                s.max_abs * 1e3
            );
        };
        if let Some(s) = &r.position {
            row("position vs reference (mm)", s);
        }
        if let Some(s) = &r.velocity {
            row("velocity vs truth (mm/s)", s);
        }
        println!();
    } else if r.reference == 0 {
        println!("accuracy: the file has no reference (laser) samples");
    }
    if r.comparator_overflow > 0 {
        println!(
            "note: {} estimates were not compared (more than {PENDING} between two reference samples)",
            r.comparator_overflow
        );
    }
    println!(
        "NIS mean: {} (≈ 1 for a consistent filter); log-likelihood {:.1}",
        if r.mean_nis.is_finite() {
            format!("{:.3}", r.mean_nis)
        } else {
            "– (no fix)".to_owned()
        },
        r.log_likelihood
    );
    println!(
        "counters: {} fixes, {} gated, {} encoder invalid, {} accelerometer invalid, {} out of order",
        c.fixes, c.gated, c.encoder_invalid, c.accel_invalid, c.out_of_order
    );
    println!(
        "wrote {} messages in {elapsed_s:.2} s ({:.0} accelerometer samples/s)",
        r.messages, rate
    );
}
