//! Generalisation on a randomised family of twin machines (`strut_sim::family`).
//!
//! For every machine: calibrate on one calibration run (it has the laser reference), then score
//! on two evaluation runs of the same machine (other seeds, other motion) whose reference is
//! stripped before any workflow sees them. Scores are against the twin's truth. Two oracles, tuned
//! on each evaluation run's own truth, set the scale:
//!
//! * the **paper oracle**: the paper's 3-state filter ([`FusionConfig::paper`], its `Q(0)`
//!   model) on a 6 × 6 log grid of `Q(0)` and `R` (each axis includes the paper's value), with the
//!   encoder latency from the run's metadata;
//! * the **family oracle**: the project's model family (the measurement form with the drive's
//!   deflection state) tuned against the truth by [`strut_kf::strut::calibration::calibrate`], or the
//!   calibrated configuration when it scores better on that truth.
//!
//! The workflows scored are in [`workflows`]. Metrics per evaluation run: position error STD
//! and RMS; the 2σ coverage of the error less its run mean by the reported `sigma_position_m`;
//! the mean NIS of the accepted fixes; and, for every encoder outage, the error (less the run
//! mean) and the σ reported at its end (coasting).

use std::fmt;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use strut_kf::strut::fusion::{Estimate, FusionConfig, ProcessNoise, flags};
use strut_kf::strut::metrics::ErrorAccumulator;
use strut_kf::strut::offline::FusedRun;
use strut_kf::strut::run::{PositionStream, Run};
use strut_kf::strut::tune::{Objective, TuneOptions, TuneParams, grid_search};
use strut_sim::family::{Family, FamilyRun, Machine, MachineParams, RunSeed, check_disjoint};
use strut_sim::sensors::Outage;

use crate::{EvalError, Result, fuse_options};

pub mod workflows;

use workflows::Calibrated;

/// Largest gap of a reference that the tuners interpolate across, s.
pub const MAX_GAP_S: f64 = 0.02;

/// Evaluation runs a machine is scored on.
pub const EVALUATION_RUNS: u32 = 2;

/// The run with its truth positions as the reference (for the oracles only).
///
/// # Errors
/// [`EvalError::Missing`] without truth.
pub fn truth_as_reference(run: &Run) -> Result<Run> {
    let truth = run.truth.as_ref().ok_or(EvalError::Missing("truth"))?;
    Ok(Run {
        reference: Some(PositionStream {
            t_ns: truth.t_ns.clone(),
            position_m: truth.position_m.clone(),
            count: None,
            valid: vec![true; truth.t_ns.len()],
        }),
        ..run.clone()
    })
}

fn workflow_err(during: &'static str) -> impl FnOnce(String) -> EvalError {
    move |error| EvalError::Workflow { during, error }
}

/// The paper oracle on a run whose reference is its truth ([`truth_as_reference`]).
///
/// # Errors
/// The tuner's.
pub fn paper_oracle(truth_run: &Run) -> Result<Calibrated> {
    let paper = FusionConfig::<f64>::paper();
    let ProcessNoise::Paper { q0_m2ps4 } = paper.process_noise else {
        return Err(EvalError::Missing("the paper's Q(0)"));
    };
    let log_axis = |lo: f64, hi: f64, with: f64| {
        let mut v: Vec<f64> = (0..5)
            .map(|i| (lo.ln() + (hi.ln() - lo.ln()) * f64::from(i) / 4.0).exp())
            .collect();
        v.push(with);
        v
    };
    let q_axis = log_axis(1e-8, 1e2, q0_m2ps4);
    let r_axis = log_axis(1e-14, 1e-6, paper.r_encoder_m2);
    let options = fuse_options(truth_run, false);
    let r = grid_search(
        truth_run,
        &paper,
        &[&q_axis, &r_axis],
        &TuneOptions {
            objective: Objective::MinReferenceError {
                max_gap_s: MAX_GAP_S,
            },
            params: TuneParams {
                process_noise: true,
                r: true,
                compliance: false,
            },
            fuse: options,
            ..TuneOptions::default()
        },
    )
    .map_err(crate::core("paper oracle grid"))?;
    Ok(Calibrated {
        config: r.config,
        options,
    })
}

/// The family oracle: the project's model family tuned against the truth of a run from
/// [`truth_as_reference`] — [`strut_kf::strut::calibration::calibrate`] with the truth as its
/// reference and at most `max_evaluations` passes — or, when it scores better on that truth,
/// the configuration of one of `also_from` (the calibrated workflow: Nelder–Mead is a local
/// search, and the oracle must not lose to a workflow of its own family on the truth it is
/// tuned on).
///
/// # Errors
/// The tuner's.
pub fn family_oracle(
    truth_run: &Run,
    max_evaluations: usize,
    also_from: &[Calibrated],
) -> Result<Calibrated> {
    let cal = strut_kf::strut::calibration::calibrate(
        truth_run,
        &strut_kf::strut::calibration::CalibrateOptions {
            max_evaluations: max_evaluations.max(10),
            ..strut_kf::strut::calibration::CalibrateOptions::default()
        },
    )
    .map_err(crate::core("family oracle tuning"))?;
    let mut best = Calibrated {
        config: cal.config,
        options: cal.fuse_options(false),
    };
    let score = |c: &Calibrated| -> f64 {
        workflows::fuse(truth_run, c, false)
            .ok()
            .and_then(|f| strut_kf::strut::tune::reference_error(truth_run, &f, MAX_GAP_S).ok())
            .map_or(f64::INFINITY, |e| e.std)
    };
    let mut best_score = score(&best);
    for c in also_from {
        let v = score(c);
        if v < best_score {
            best_score = v;
            best = *c;
        }
    }
    Ok(best)
}

/// What is scored, in table order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Workflow {
    /// The paper's filter grid-tuned on the evaluation run's truth.
    PaperOracle,
    /// The project's model family tuned on the evaluation run's truth.
    FamilyOracle,
    /// [`workflows::paper`].
    Paper,
    /// [`workflows::default_config`] on the (reference-free) evaluation run.
    Default,
    /// [`workflows::calibrate`] on the calibration run, forward.
    Calibrated,
    /// The same, RTS-smoothed.
    CalibratedSmooth,
}

/// Every workflow, in table order.
pub const WORKFLOWS: [Workflow; 6] = [
    Workflow::PaperOracle,
    Workflow::FamilyOracle,
    Workflow::Paper,
    Workflow::Default,
    Workflow::Calibrated,
    Workflow::CalibratedSmooth,
];

impl Workflow {
    /// Its name in tables.
    pub fn name(self) -> &'static str {
        match self {
            Workflow::PaperOracle => "oracle: paper filter, grid on truth",
            Workflow::FamilyOracle => "oracle: project family, tuned on truth",
            Workflow::Paper => "paper configuration",
            Workflow::Default => "default (auto on the run)",
            Workflow::Calibrated => "calibrated (forward)",
            Workflow::CalibratedSmooth => "calibrated + smooth",
        }
    }

    /// Its short key (JSON).
    pub fn key(self) -> &'static str {
        match self {
            Workflow::PaperOracle => "paper_oracle",
            Workflow::FamilyOracle => "family_oracle",
            Workflow::Paper => "paper",
            Workflow::Default => "default",
            Workflow::Calibrated => "calibrated",
            Workflow::CalibratedSmooth => "calibrated_smooth",
        }
    }
}

/// The error and reported σ at the end of one encoder outage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coast {
    /// Outage length, s.
    pub outage_s: f64,
    /// Position error less the run's mean error, m.
    pub error_m: f64,
    /// `sigma_position_m` reported then, m.
    pub sigma_m: f64,
}

/// The score of one workflow on one evaluation run.
#[derive(Debug, Clone, PartialEq)]
pub struct Score {
    /// STD of the position error against the truth, m.
    pub std_m: f64,
    /// RMS position error, m.
    pub rms_m: f64,
    /// Mean position error, m.
    pub mean_m: f64,
    /// Estimates whose error less the mean lies within 2σ.
    pub covered: usize,
    /// Estimates compared.
    pub compared: usize,
    /// Mean NIS of the accepted fixes.
    pub nis_mean: f64,
    /// Accepted fixes.
    pub fixes: u64,
    /// One entry per encoder outage.
    pub coasts: Vec<Coast>,
    /// Why the workflow produced no estimate on this run (the figures above are then NaN/0).
    pub failure: Option<String>,
}

impl Score {
    /// The score of a workflow that failed on the run: counted, never averaged.
    pub fn failed(error: String) -> Self {
        Self {
            std_m: f64::NAN,
            rms_m: f64::NAN,
            mean_m: f64::NAN,
            covered: 0,
            compared: 0,
            nis_mean: f64::NAN,
            fixes: 0,
            coasts: Vec::new(),
            failure: Some(error),
        }
    }
}

/// Scores the forward (or, with `smoothed`, the smoothed) estimates of `fused` against the
/// truth of `run`; `outages` are the run's encoder outages.
///
/// # Errors
/// [`EvalError::Missing`] without truth or smoothed estimates, or when the estimates are not at
/// the truth's stamps.
pub fn score(run: &Run, outages: &[Outage], fused: &FusedRun, smoothed: bool) -> Result<Score> {
    let truth = run.truth.as_ref().ok_or(EvalError::Missing("truth"))?;
    let es: &[Estimate<f64>] = if smoothed {
        fused
            .smoothed
            .as_deref()
            .ok_or(EvalError::Missing("smoothed estimates"))?
    } else {
        &fused.estimates
    };
    if es.len() != truth.t_ns.len() || es.iter().zip(&truth.t_ns).any(|(e, &t)| e.t_ns != t) {
        return Err(EvalError::Missing("estimates at the truth's stamps"));
    }
    let usable = |e: &Estimate<f64>| e.flags & flags::UNINITIALISED == 0;
    let mut acc = ErrorAccumulator::new();
    for (e, p) in es.iter().zip(&truth.position_m) {
        if usable(e) {
            acc.push(e.position_m - p);
        } else {
            acc.skip();
        }
    }
    let stats = acc.finish().map_err(crate::core("position error"))?;
    let mut covered = 0;
    for (e, p) in es.iter().zip(&truth.position_m) {
        if usable(e) && (e.position_m - p - stats.mean).abs() <= 2.0 * e.sigma_position_m {
            covered += 1;
        }
    }
    let coasts = outages
        .iter()
        .filter_map(|o| {
            let end_ns = (o.end_s() * 1e9) as u64;
            let i = es.partition_point(|e| e.t_ns < end_ns).checked_sub(1)?;
            let e = &es[i];
            usable(e).then(|| Coast {
                outage_s: o.duration_s,
                error_m: e.position_m - truth.position_m[i] - stats.mean,
                sigma_m: e.sigma_position_m,
            })
        })
        .collect();
    Ok(Score {
        std_m: stats.std,
        rms_m: stats.rms,
        mean_m: stats.mean,
        covered,
        compared: stats.n,
        nis_mean: fused.mean_nis,
        fixes: fused.counters.fixes,
        coasts,
        failure: None,
    })
}

/// Options of [`evaluate_family`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FamilyOptions {
    /// Seed of the family.
    pub family_seed: u64,
    /// Machines 0..N.
    pub machines: usize,
    /// Worker threads (machines run in parallel).
    pub jobs: usize,
    /// Length of every run, s (the family's 20 s; shorter only for quick tests).
    pub run_s: f64,
    /// Nelder–Mead budget of the family oracle, forward passes.
    pub oracle_evaluations: usize,
}

impl Default for FamilyOptions {
    fn default() -> Self {
        Self {
            family_seed: 1,
            machines: 30,
            jobs: 2,
            run_s: strut_sim::family::RUN_S,
            oracle_evaluations: 300,
        }
    }
}

/// Everything measured on one machine.
#[derive(Debug, Clone, PartialEq)]
pub struct MachineResult {
    /// Index in the family.
    pub index: usize,
    /// Name.
    pub name: String,
    /// Drawn parameters.
    pub params: MachineParams,
    /// Seed of the calibration run.
    pub calibration_seed: RunSeed,
    /// Seeds of the evaluation runs.
    pub evaluation_seeds: Vec<RunSeed>,
    /// Motion profile of each evaluation run.
    pub evaluation_motion: Vec<&'static str>,
    /// The calibrated configuration.
    pub calibrated: Calibrated,
    /// `scores[run][workflow]`, workflows in [`WORKFLOWS`] order.
    pub scores: Vec<Vec<Score>>,
    /// Wall time of the machine, s.
    pub elapsed_s: f64,
}

impl MachineResult {
    /// Mean STD of `w` over the evaluation runs, m.
    pub fn std_m(&self, w: Workflow) -> f64 {
        let k = WORKFLOWS.iter().position(|&x| x == w).unwrap_or(0);
        self.scores.iter().map(|s| s[k].std_m).sum::<f64>() / self.scores.len().max(1) as f64
    }
}

fn score_run(ev: FamilyRun, calibrated: &Calibrated, oracle_evals: usize) -> Result<Vec<Score>> {
    let outages = ev.config.encoder_outages.clone();
    let truth_run = truth_as_reference(&ev.run)?;
    // The workflows never see the reference; the truth stays for scoring only.
    let blind = Run {
        reference: None,
        ..ev.run
    };
    let paper_o = paper_oracle(&truth_run)?;
    let family_o = family_oracle(&truth_run, oracle_evals, &[*calibrated])?;
    // A workflow that fails on a run is scored as failed (and counted), not fatal.
    let s = |run: &Run, c: std::result::Result<Calibrated, String>, smooth: bool| match c
        .and_then(|c| workflows::fuse(run, &c, smooth))
    {
        Ok(fused) => score(&blind, &outages, &fused, smooth),
        Err(e) => Ok(Score::failed(e)),
    };
    Ok(vec![
        s(&truth_run, Ok(paper_o), false)?,
        s(&truth_run, Ok(family_o), false)?,
        s(&blind, Ok(workflows::paper()), false)?,
        s(&blind, workflows::default_config(&blind), false)?,
        s(&blind, Ok(*calibrated), false)?,
        s(&blind, Ok(*calibrated), true)?,
    ])
}

/// Calibrates on the machine's calibration run and scores every workflow on its evaluation
/// runs (see the module docs).
///
/// # Errors
/// The simulator's, the workflows' and the tuners' errors; [`EvalError::Sim`] when a seed is
/// used in both roles.
pub fn evaluate_machine(m: &Machine, oracle_evaluations: usize) -> Result<MachineResult> {
    let t0 = Instant::now();
    let cal = m.calibration_run(0)?;
    let evals: Vec<FamilyRun> = (0..EVALUATION_RUNS)
        .map(|k| m.evaluation_run(k))
        .collect::<std::result::Result<_, _>>()?;
    let evaluation_seeds: Vec<RunSeed> = evals.iter().map(|e| e.seed).collect();
    check_disjoint(&[cal.seed], &evaluation_seeds)?;
    let calibrated = workflows::calibrate(&cal.run).map_err(workflow_err("calibrate"))?;
    drop(cal.run);
    let evaluation_motion = evals.iter().map(|e| e.profile.name()).collect();
    let scores = evals
        .into_iter()
        .map(|ev| score_run(ev, &calibrated, oracle_evaluations))
        .collect::<Result<_>>()?;
    Ok(MachineResult {
        index: m.index,
        name: m.name.clone(),
        params: m.params,
        calibration_seed: cal.seed,
        evaluation_seeds,
        evaluation_motion,
        calibrated,
        scores,
        elapsed_s: t0.elapsed().as_secs_f64(),
    })
}

/// Median and 90th percentile (nearest rank) of `xs`; NaN for none.
pub fn median_p90(xs: &[f64]) -> (f64, f64) {
    let mut v: Vec<f64> = xs.iter().copied().filter(|x| !x.is_nan()).collect();
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let median = if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    let p90 = v[((0.9 * n as f64).ceil() as usize).clamp(1, n) - 1];
    (median, p90)
}

/// One row of the family table: a workflow's figures over the machines.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// The workflow.
    pub workflow: Workflow,
    /// Median and 90th percentile over machines of the STD (mean of its evaluation runs), µm.
    pub std_um: (f64, f64),
    /// Median and 90th percentile of the RMS, µm.
    pub rms_um: (f64, f64),
    /// Median and 90th percentile of STD ÷ the family oracle's.
    pub vs_family: (f64, f64),
    /// Median and 90th percentile of STD ÷ the paper oracle's.
    pub vs_paper_oracle: (f64, f64),
    /// Machines on which this STD exceeds the paper configuration's.
    pub worse_than_paper: usize,
    /// 2σ coverage of the error less its run mean, pooled over every evaluation run.
    pub coverage: f64,
    /// NIS mean over the accepted fixes of every evaluation run.
    pub nis_mean: f64,
    /// Median |error| at the end of the outages, µm.
    pub coast_error_um: f64,
    /// Median σ reported there, µm.
    pub coast_sigma_um: f64,
    /// Fraction of outage ends with |error| ≤ 2σ.
    pub coast_within_2sigma: f64,
    /// Evaluation runs on which the workflow failed ([`Score::failure`]; left out above).
    pub failed_runs: usize,
}

/// The whole evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct FamilyReport {
    /// Options it ran with.
    pub options: FamilyOptions,
    /// One result per machine, by index.
    pub machines: Vec<MachineResult>,
    /// One row per workflow, in [`WORKFLOWS`] order.
    pub rows: Vec<Row>,
    /// Median and 90th percentile over machines of smoothed ÷ forward STD (calibrated).
    pub smooth_ratio: (f64, f64),
    /// Mean of that ratio over the machines with thermal growth ≤ 10 µm, and their number.
    pub smooth_ratio_cool: (f64, usize),
    /// Machines where smoothing raised the STD.
    pub smooth_worse: usize,
    /// Wall time, s.
    pub elapsed_s: f64,
}

fn row(machines: &[MachineResult], w: Workflow) -> Row {
    let k = WORKFLOWS.iter().position(|&x| x == w).unwrap_or(0);
    let per = |f: &dyn Fn(&MachineResult) -> f64| machines.iter().map(f).collect::<Vec<_>>();
    let um = |xs: Vec<f64>| {
        let (a, b) = median_p90(&xs);
        (a * 1e6, b * 1e6)
    };
    let rms = |m: &MachineResult| {
        m.scores.iter().map(|s| s[k].rms_m).sum::<f64>() / m.scores.len().max(1) as f64
    };
    let all = || {
        machines
            .iter()
            .flat_map(|m| m.scores.iter().map(move |s| &s[k]))
    };
    let (covered, compared) = all().fold((0, 0), |(a, b), s| (a + s.covered, b + s.compared));
    let (nis_sum, fixes) = all()
        .filter(|s| s.nis_mean.is_finite())
        .fold((0.0, 0_u64), |(a, b), s| {
            (a + s.nis_mean * s.fixes as f64, b + s.fixes)
        });
    let coasts: Vec<Coast> = all().flat_map(|s| s.coasts.iter().copied()).collect();
    let within = coasts
        .iter()
        .filter(|c| c.error_m.abs() <= 2.0 * c.sigma_m)
        .count();
    Row {
        workflow: w,
        std_um: um(per(&|m| m.std_m(w))),
        rms_um: um(per(&rms)),
        vs_family: median_p90(&per(&|m| m.std_m(w) / m.std_m(Workflow::FamilyOracle))),
        vs_paper_oracle: median_p90(&per(&|m| m.std_m(w) / m.std_m(Workflow::PaperOracle))),
        worse_than_paper: machines
            .iter()
            .filter(|m| m.std_m(w) > m.std_m(Workflow::Paper))
            .count(),
        coverage: covered as f64 / compared.max(1) as f64,
        nis_mean: nis_sum / fixes.max(1) as f64,
        coast_error_um: median_p90(&coasts.iter().map(|c| c.error_m.abs()).collect::<Vec<_>>()).0
            * 1e6,
        coast_sigma_um: median_p90(&coasts.iter().map(|c| c.sigma_m).collect::<Vec<_>>()).0 * 1e6,
        coast_within_2sigma: within as f64 / coasts.len().max(1) as f64,
        failed_runs: all().filter(|s| s.failure.is_some()).count(),
    }
}

impl FamilyReport {
    /// Aggregates machine results (sorted by index).
    pub fn new(options: FamilyOptions, mut machines: Vec<MachineResult>, elapsed_s: f64) -> Self {
        machines.sort_by_key(|m| m.index);
        let rows = WORKFLOWS.iter().map(|&w| row(&machines, w)).collect();
        let ratio =
            |m: &MachineResult| m.std_m(Workflow::CalibratedSmooth) / m.std_m(Workflow::Calibrated);
        let ratios: Vec<f64> = machines.iter().map(ratio).collect();
        let cool: Vec<f64> = machines
            .iter()
            .filter(|m| m.params.thermal_growth_um <= 10.0)
            .map(ratio)
            .collect();
        Self {
            options,
            rows,
            smooth_ratio: median_p90(&ratios),
            smooth_ratio_cool: (
                cool.iter().sum::<f64>() / cool.len().max(1) as f64,
                cool.len(),
            ),
            smooth_worse: ratios.iter().filter(|&&r| r > 1.0).count(),
            machines,
            elapsed_s,
        }
    }

    /// The row of a workflow.
    pub fn row(&self, w: Workflow) -> &Row {
        let k = WORKFLOWS.iter().position(|&x| x == w).unwrap_or(0);
        &self.rows[k]
    }
}

/// Every machine's run seeds, checked disjoint across the whole family before anything runs.
fn check_family_seeds(family: &Family, machines: usize) -> Result<()> {
    use strut_sim::family::RunRole;
    let mut cal = Vec::with_capacity(machines);
    let mut ev = Vec::with_capacity(machines * EVALUATION_RUNS as usize);
    for i in 0..machines {
        let m = family.machine(i);
        cal.push(m.seed(RunRole::Calibration, 0));
        ev.extend((0..EVALUATION_RUNS).map(|k| m.seed(RunRole::Evaluation, k)));
    }
    Ok(check_disjoint(&cal, &ev)?)
}

/// Runs the whole evaluation: machines `0..opts.machines` of the family on `opts.jobs`
/// threads; `progress` is called once per finished machine.
///
/// # Errors
/// The first machine's error; [`EvalError::Missing`] for no machines.
pub fn evaluate_family(
    opts: &FamilyOptions,
    progress: &(dyn Fn(&MachineResult) + Sync),
) -> Result<FamilyReport> {
    if opts.machines == 0 {
        return Err(EvalError::Missing("machine to evaluate"));
    }
    let t0 = Instant::now();
    let family = Family::new(opts.family_seed).with_run_s(opts.run_s);
    check_family_seeds(&family, opts.machines)?;
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Result<MachineResult>>> = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..opts.jobs.clamp(1, opts.machines) {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= opts.machines {
                        break;
                    }
                    let r = evaluate_machine(&family.machine(i), opts.oracle_evaluations);
                    if let Ok(m) = &r {
                        progress(m);
                    }
                    let failed = r.is_err();
                    results
                        .lock()
                        .unwrap_or_else(std::sync::PoisonError::into_inner)
                        .push(r);
                    if failed {
                        // Stop handing out machines: the evaluation fails anyway.
                        next.store(opts.machines, Ordering::Relaxed);
                    }
                }
            });
        }
    });
    let machines = results
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .into_iter()
        .collect::<Result<Vec<_>>>()?;
    Ok(FamilyReport::new(
        *opts,
        machines,
        t0.elapsed().as_secs_f64(),
    ))
}

fn pair(p: (f64, f64), digits: usize) -> String {
    format!("{:.digits$} [{:.digits$}]", p.0, p.1)
}

impl fmt::Display for FamilyReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let o = &self.options;
        writeln!(
            f,
            "Randomised family {}: {} machines, runs of {} s; per machine 1 calibration run, \
             {} evaluation runs scored against the truth (reference stripped); {:.0} s wall, {} jobs.",
            o.family_seed,
            self.machines.len(),
            o.run_s,
            EVALUATION_RUNS,
            self.elapsed_s,
            o.jobs
        )?;
        writeln!(
            f,
            "Median [90th percentile] over machines; coverage pooled over evaluation runs; \
             NIS mean over accepted fixes; coasting at the end of every encoder outage."
        )?;
        writeln!(f)?;
        writeln!(
            f,
            "| workflow | STD µm | RMS µm | ÷ family oracle | ÷ paper oracle | worse than paper | 2σ coverage | NIS mean | coast |e| µm | coast σ µm | coast ≤ 2σ | failed runs |"
        )?;
        writeln!(f, "|---|---|---|---|---|---|---|---|---|---|---|---|")?;
        for r in &self.rows {
            writeln!(
                f,
                "| {} | {} | {} | {} | {} | {}/{} | {:.1} % | {:.2} | {:.1} | {:.1} | {:.0} % | {} |",
                r.workflow.name(),
                pair(r.std_um, 1),
                pair(r.rms_um, 1),
                pair(r.vs_family, 2),
                pair(r.vs_paper_oracle, 2),
                r.worse_than_paper,
                self.machines.len(),
                100.0 * r.coverage,
                r.nis_mean,
                r.coast_error_um,
                r.coast_sigma_um,
                100.0 * r.coast_within_2sigma,
                r.failed_runs
            )?;
        }
        writeln!(f)?;
        writeln!(
            f,
            "Smoothed ÷ forward STD (calibrated): median {} ; mean {:.3} over the {} machines with \
             thermal growth ≤ 10 µm (target ≤ 1/1.3 = 0.769); smoothing raised the STD on {}/{} machines.",
            pair(self.smooth_ratio, 3),
            self.smooth_ratio_cool.0,
            self.smooth_ratio_cool.1,
            self.smooth_worse,
            self.machines.len()
        )?;
        self.fmt_targets(f)?;
        writeln!(f)?;
        self.fmt_machines(f)
    }
}

impl FamilyReport {
    fn fmt_targets(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let cal = self.row(Workflow::Calibrated);
        let def = self.row(Workflow::Default);
        let check = |ok: bool| if ok { "met" } else { "NOT met" };
        writeln!(f)?;
        writeln!(f, "Targets:")?;
        writeln!(
            f,
            "- calibrated ≤ 1.1× family oracle (p90 ≤ 1.5×): {} — {}",
            pair(cal.vs_family, 2),
            check(cal.vs_family.0 <= 1.1 && cal.vs_family.1 <= 1.5)
        )?;
        writeln!(
            f,
            "- calibrated ≤ 1.0× paper oracle (median): {:.2} — {}",
            cal.vs_paper_oracle.0,
            check(cal.vs_paper_oracle.0 <= 1.0)
        )?;
        writeln!(
            f,
            "- default ≤ 1.5× family oracle (p90 ≤ 2.5×): {} — {}",
            pair(def.vs_family, 2),
            check(def.vs_family.0 <= 1.5 && def.vs_family.1 <= 2.5)
        )?;
        let never_worse = self.rows[2..].iter().all(|r| r.worse_than_paper == 0);
        writeln!(
            f,
            "- never worse than the paper configuration: {}",
            check(never_worse)
        )?;
        let cov_ok = self.rows[2..].iter().all(|r| r.coverage >= 0.9)
            && cal.coverage <= 0.99
            && self.row(Workflow::CalibratedSmooth).coverage <= 0.99;
        writeln!(
            f,
            "- coverage ≥ 90 % for every workflow, ≤ 99 % for calibrated: {}",
            check(cov_ok)
        )?;
        let nis_ok = self.rows[2..]
            .iter()
            .all(|r| (0.7..=1.5).contains(&r.nis_mean));
        writeln!(f, "- NIS mean in [0.7, 1.5]: {}", check(nis_ok))?;
        writeln!(
            f,
            "- smoothing never worse than forward: {}; ≥ 1.3× lower STD at thermal ≤ 10 µm: {}",
            check(self.smooth_worse == 0),
            check(self.smooth_ratio_cool.1 > 0 && self.smooth_ratio_cool.0 <= 1.0 / 1.3)
        )?;
        Ok(())
    }

    fn fmt_machines(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "| machine | parameters | motion (eval runs) | STD µm: paper oracle / family oracle / paper / default / calibrated / smoothed | s |"
        )?;
        writeln!(f, "|---|---|---|---|---|")?;
        for m in &self.machines {
            let stds: Vec<String> = WORKFLOWS
                .iter()
                .map(|&w| format!("{:.1}", m.std_m(w) * 1e6))
                .collect();
            writeln!(
                f,
                "| {} | {} | {} | {} | {:.0} |",
                m.index,
                m.params.summary(),
                m.evaluation_motion.join(", "),
                stds.join(" / "),
                m.elapsed_s
            )?;
        }
        for m in &self.machines {
            for (k, run) in m.scores.iter().enumerate() {
                for (w, sc) in WORKFLOWS.iter().zip(run) {
                    if let Some(e) = &sc.failure {
                        writeln!(
                            f,
                            "- machine {} evaluation run {k}, {}: failed: {e}",
                            m.index,
                            w.name()
                        )?;
                    }
                }
            }
        }
        Ok(())
    }
}

/// The command line of the family diagnostics in `examples/` (`FAMILY_SEED N…`): the family of the
/// first number and the numbers after it (machines, or a first machine and a count). Arguments
/// that are not numbers are skipped. `None` without a family number.
pub fn diagnostic_args() -> Option<(Family, Vec<u64>)> {
    let mut a = std::env::args()
        .skip(1)
        .filter_map(|s| s.parse::<u64>().ok());
    let family = a.next()?;
    Some((Family::new(family), a.collect()))
}
