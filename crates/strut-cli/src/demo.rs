//! `strut demo`: the paper's table on the twin, and the data and plots of its Fig. 6 and 7.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use plotters::style::RGBColor;
use strut_eval::{PaperTable, Summary, Trace};
use strut_kf::strut::fusion::FusionConfig;
use strut_kf::strut::metrics::{DEFAULT_MAX_REFERENCE_GAP_NS, for_each_reference_error};
use strut_kf::strut::offline::{FuseOptions, fuse_run};
use strut_kf::strut::run::{PositionStream, Run};
use strut_sim::SimConfig;

use crate::common::{CliError, CmdResult, Outcome, core, io, num, preset_parser};
use crate::plot::{Curve, Panel, svg, thin};

/// Arguments of `strut demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Number of seeds (runs 0..N) in the Monte-Carlo table.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..=10_000))]
    pub seeds: u64,
    /// Preset of the twin.
    #[arg(long, default_value = "gao2007", value_parser = preset_parser())]
    pub preset: String,
    /// Seed of the calibration run the best filters are tuned on (not evaluated).
    #[arg(long, default_value_t = 1000)]
    pub calibration_seed: u64,
    /// Where to write table.md, table.json, fig6.csv/svg, fig7.csv/svg, family.md.
    #[arg(long, default_value = "out/demo", value_name = "DIR")]
    pub out: PathBuf,
    /// Machines of the small randomised-family table (runs shortened to 10 s, a smaller
    /// oracle budget; `strut eval-family` is the full evaluation); 0 leaves it out.
    #[arg(long, default_value_t = 1, value_name = "N", value_parser = clap::value_parser!(u64).range(0..=8))]
    pub family: u64,
    /// The hexapod's tool-point table instead (FK of the encoders alone against FK of the
    /// fused legs, both against the truth, on hexapod-gough and hexapod-gough-b) and its
    /// pose-error plot; `--calibration-seed` is the hexapod-gough run the legs are tuned on.
    #[arg(long)]
    pub hexapod: bool,
}

/// Run length of the demo's family table, s.
const DEMO_FAMILY_RUN_S: f64 = 10.0;
/// Nelder–Mead budget of the demo's family oracle.
const DEMO_FAMILY_ORACLE_EVALUATIONS: usize = 100;

/// The paper's published figures (Sec. IV), for the printout.
const PAPER: &str = "\
The paper's published STD position errors against the laser (300 mm move): raw inertial 40 mm, \
pre-corrected inertial 16 mm, KF on raw data 0.15 mm, KF on pre-corrected data 0.12 mm.";

fn summary_json(s: Summary) -> serde_json::Value {
    serde_json::json!({ "mean": num(s.mean), "ci95": num(s.ci95) })
}

fn table_json(t: &PaperTable) -> serde_json::Value {
    let cfg = |c: &FusionConfig<f64>| {
        serde_json::from_str::<serde_json::Value>(&strut_io::config::config_to_json(c))
            .unwrap_or_default()
    };
    serde_json::json!({
        "preset": t.preset,
        "seeds": t.seeds,
        "calibration_seed": t.calibration_seed,
        "units": { "pos": "mm", "vel": "mm/s" },
        "statistic": "mean over seeds ± half-width of the 95 % confidence interval (Student t)",
        "rows": t.rows.iter().map(|r| serde_json::json!({
            "name": r.name,
            "paper_std_mm": r.paper_std_mm,
            "pos_std_mm": summary_json(r.pos_std_mm),
            "pos_rms_mm": summary_json(r.pos_rms_mm),
            "pos_max_mm": summary_json(r.pos_max_mm),
            "vel_std_mmps": summary_json(r.vel_std_mmps),
            "vel_rms_mmps": summary_json(r.vel_rms_mmps),
            "vel_max_mmps": summary_json(r.vel_max_mmps),
        })).collect::<Vec<_>>(),
        "best_forward_config": cfg(&t.best),
        "best_smoothed_config": cfg(&t.best_smooth),
    })
}

/// The reference at `t_ns`, by the core's one interpolator
/// ([`for_each_reference_error`] of zero estimates; NaN where the reference has a gap of more
/// than 20 ms or ends).
fn resample(r: &PositionStream, t_ns: &[u64]) -> Vec<f64> {
    let zeros = vec![0.0; t_ns.len()];
    let mut out = vec![f64::NAN; t_ns.len()];
    for_each_reference_error(
        t_ns,
        &zeros,
        &r.t_ns,
        &r.position_m,
        Some(&r.valid),
        DEFAULT_MAX_REFERENCE_GAP_NS,
        |i, e| {
            if let Some(e) = e {
                out[i] = -e;
            }
        },
    );
    out
}

fn write(path: &Path, text: &str) -> Result<(), CliError> {
    std::fs::write(path, text).map_err(io(path, "cannot write"))
}

fn cell(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.6}")
    } else {
        String::new()
    }
}

const BLUE: RGBColor = RGBColor(31, 119, 180);
const ORANGE: RGBColor = RGBColor(255, 127, 14);
const GREEN: RGBColor = RGBColor(44, 160, 44);
const RED: RGBColor = RGBColor(214, 39, 40);
const BLACK: RGBColor = RGBColor(0, 0, 0);

/// Fig. 6: position of seed 0 (laser, raw inertial, KF paper, best), and the filters' errors.
fn fig6(run: &Run, t: &PaperTable, dir: &Path) -> Result<(), CliError> {
    let reference = run
        .reference
        .as_ref()
        .ok_or_else(|| CliError::data("the preset has no laser reference: no Fig. 6"))?;
    let raw = strut_eval::inertial_only(run).map_err(core("inertial integration"))?;
    let (pre, _) = strut_eval::precorrect(run).map_err(core("pre-correction"))?;
    let paper = fuse_run(run, &FusionConfig::paper(), &FuseOptions::default())
        .map_err(core("fusion (KF paper)"))?;
    let best = fuse_run(&pre, &t.best, &FuseOptions::default()).map_err(core("fusion (best)"))?;
    let paper = Trace::from_estimates(&paper.estimates);
    let best = Trace::from_estimates(&best.estimates);
    let tt = &run.accel.t_ns;
    let laser = resample(reference, tt);
    let mut csv =
        String::from("t_s,laser_reference_mm,raw_inertial_mm,kf_paper_raw_mm,best_forward_mm\n");
    for i in 0..tt.len() {
        let _ = writeln!(
            csv,
            "{:.6},{},{},{},{}",
            tt[i] as f64 * 1e-9,
            cell(laser[i] * 1e3),
            cell(raw.position_m[i] * 1e3),
            cell(paper.position_m[i] * 1e3),
            cell(best.position_m[i] * 1e3)
        );
    }
    write(&dir.join("fig6.csv"), &csv)?;
    let s = |i: usize| tt[i] as f64 * 1e-9;
    let series = |v: &[f64]| thin((0..tt.len()).map(|i| (s(i), v[i] * 1e3)).collect(), 3000);
    let err = |v: &[f64]| {
        thin(
            (0..tt.len())
                .map(|i| (s(i), (v[i] - laser[i]) * 1e3))
                .collect(),
            3000,
        )
    };
    svg(
        &dir.join("fig6.svg"),
        &[
            Panel {
                title: "Fig. 6 (twin, seed 0): strut position",
                x_label: "t (s)",
                y_label: "position (mm)",
                curves: vec![
                    Curve {
                        name: "laser reference",
                        colour: BLACK,
                        points: series(&laser),
                    },
                    Curve {
                        name: "raw inertial",
                        colour: RED,
                        points: series(&raw.position_m),
                    },
                    Curve {
                        name: "KF paper (raw data)",
                        colour: BLUE,
                        points: series(&paper.position_m),
                    },
                    Curve {
                        name: "best forward (project)",
                        colour: GREEN,
                        points: series(&best.position_m),
                    },
                ],
            },
            Panel {
                title: "error against the laser",
                x_label: "t (s)",
                y_label: "error (mm)",
                curves: vec![
                    Curve {
                        name: "KF paper (raw data)",
                        colour: BLUE,
                        points: err(&paper.position_m),
                    },
                    Curve {
                        name: "best forward (project)",
                        colour: GREEN,
                        points: err(&best.position_m),
                    },
                ],
            },
        ],
    )
}

/// Fig. 7: velocity of the paper's filter for Q(0) = 100², 1², 0.01² against the truth.
fn fig7(run: &Run, dir: &Path) -> Result<(), CliError> {
    let q0s = [1e4, 1.0, 1e-4];
    let sw = strut_eval::q_sweep(run, &q0s)?;
    let n = sw
        .t_ns
        .len()
        .min(sw.true_velocity_mps.len())
        .min(sw.velocity_mps.iter().map(Vec::len).min().unwrap_or(0));
    let mut csv = String::from(
        "t_s,true_velocity_mps,velocity_q100sq_mps,velocity_q1sq_mps,velocity_q0.01sq_mps\n",
    );
    for i in 0..n {
        let _ = writeln!(
            csv,
            "{:.6},{},{},{},{}",
            sw.t_ns[i] as f64 * 1e-9,
            cell(sw.true_velocity_mps[i]),
            cell(sw.velocity_mps[0][i]),
            cell(sw.velocity_mps[1][i]),
            cell(sw.velocity_mps[2][i])
        );
    }
    write(&dir.join("fig7.csv"), &csv)?;
    let series = |v: &[f64]| {
        thin(
            (0..n).map(|i| (sw.t_ns[i] as f64 * 1e-9, v[i])).collect(),
            3000,
        )
    };
    svg(
        &dir.join("fig7.svg"),
        &[Panel {
            title: "Fig. 7 (twin, seed 0): velocity of the paper's filter for three Q(0)",
            x_label: "t (s)",
            y_label: "velocity (m/s)",
            curves: vec![
                Curve {
                    name: "Q(0) = 100²",
                    colour: RED,
                    points: series(&sw.velocity_mps[0]),
                },
                Curve {
                    name: "Q(0) = 1²",
                    colour: ORANGE,
                    points: series(&sw.velocity_mps[1]),
                },
                Curve {
                    name: "Q(0) = 0.01²",
                    colour: BLUE,
                    points: series(&sw.velocity_mps[2]),
                },
                Curve {
                    name: "true velocity",
                    colour: BLACK,
                    points: series(&sw.true_velocity_mps),
                },
            ],
        }],
    )
}

/// Runs `demo`.
pub fn run(a: &DemoArgs) -> CmdResult {
    if a.hexapod {
        return crate::hexapod_cmd::demo(a);
    }
    let t0 = Instant::now();
    let sim = SimConfig::preset(&a.preset)?;
    let seeds: Vec<u64> = (0..a.seeds).collect();
    eprintln!(
        "strut demo: preset {}, {} seeds, best filters tuned on calibration seed {} …",
        a.preset, a.seeds, a.calibration_seed
    );
    let table = strut_eval::paper_table(&sim, &seeds, a.calibration_seed)?;
    println!("{table}");
    println!("{PAPER}");
    println!();
    std::fs::create_dir_all(&a.out).map_err(io(&a.out, "cannot create the output folder"))?;
    write(&a.out.join("table.md"), &format!("{table}\n{PAPER}\n"))?;
    let json = serde_json::to_string_pretty(&table_json(&table))
        .map_err(|e| CliError::data(format!("table.json: {e}")))?;
    write(&a.out.join("table.json"), &(json + "\n"))?;
    let run0 = strut_sim::simulate(&sim, 0)?;
    fig6(&run0, &table, &a.out)?;
    fig7(&run0, &a.out)?;
    if a.family > 0 {
        let opts = strut_eval::family::FamilyOptions {
            machines: a.family as usize,
            run_s: DEMO_FAMILY_RUN_S,
            oracle_evaluations: DEMO_FAMILY_ORACLE_EVALUATIONS,
            ..strut_eval::family::FamilyOptions::default()
        };
        eprintln!(
            "strut demo: randomised family, {} machines, {DEMO_FAMILY_RUN_S} s runs (the full \
             evaluation is `strut eval-family`) …",
            opts.machines
        );
        let family = crate::eval_family::evaluate(&opts)?;
        println!("{family}");
        write(&a.out.join("family.md"), &family.to_string())?;
    }
    println!(
        "wrote {dir}/table.md, {dir}/table.json, {dir}/fig6.csv, {dir}/fig6.svg, {dir}/fig7.csv, {dir}/fig7.svg, {dir}/family.md ({:.1} s)",
        t0.elapsed().as_secs_f64(),
        dir = a.out.display()
    );
    Ok(Outcome::Ok)
}
