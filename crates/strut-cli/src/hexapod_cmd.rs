//! The hexapod's commands (`docs/hexapod.md`): `strut simulate --preset hexapod-…`,
//! `strut hexapod-calibrate`, `strut fuse` of a hexapod file and `strut demo --hexapod`. They
//! parse and print; `strut_io::hexapod`, `strut_eval::hexapod` and the core decide.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use plotters::style::RGBColor;
use strut_eval::Summary;
use strut_eval::hexapod::{HexapodTable, SKIP_S, configs_of, fuse};
use strut_io::hexapod::{
    HexapodWriteOptions, calibrate_hexapod, fuse_hexapod_file, hexapod_report, read_hexapod,
    read_leg_configs, report_latency_s, write_hexapod, write_leg_configs,
};
use strut_io::pipeline::writer_options;
use strut_kf::hexapod::fusion::pose_flags;
use strut_kf::hexapod::run::{PoseFit, ToolErrors, encoder_only_poses, tool_error_series};
use strut_sim::hexapod::{PRESET_NAMES, preset, simulate_hexapod};

use crate::common::{CliError, CmdResult, Outcome, io, num};
use crate::demo::DemoArgs;
use crate::fuse::FuseArgs;
use crate::plot::{Curve, Panel, svg, thin};
use crate::simulate::SimulateArgs;

/// Every preset `strut simulate --preset` takes: the strut twin's and the hexapod's.
pub fn all_presets_parser() -> clap::builder::PossibleValuesParser {
    clap::builder::PossibleValuesParser::new(
        strut_sim::presets::NAMES
            .iter()
            .chain(PRESET_NAMES.iter())
            .copied(),
    )
}

/// Whether `name` is a hexapod preset.
pub fn is_hexapod_preset(name: &str) -> bool {
    PRESET_NAMES.contains(&name)
}

/// `strut simulate --preset hexapod-…`.
pub fn simulate(a: &SimulateArgs) -> CmdResult {
    if a.static_s.is_some() || a.duration_s.is_some() {
        return Err(CliError::usage(
            "--static-s and --duration-s are for the strut presets; a hexapod preset runs its path",
        ));
    }
    let cfg = preset(&a.preset)?;
    let t0 = Instant::now();
    let run = simulate_hexapod(&cfg, a.seed)?;
    let opts = HexapodWriteOptions {
        writer: writer_options(
            a.write.compression.into(),
            a.write.block,
            Some(cfg.accel.timing.rate_hz),
        ),
        ..HexapodWriteOptions::default()
    };
    let stats = write_hexapod(&a.output, &run, None, &opts)?;
    eprintln!(
        "wrote {} (preset {}, seed {}, legs leg1…leg6, geometry {}, {:.2} s: {} accelerometer and {} encoder samples a leg, {} tracker poses; {} messages) in {:.2} s",
        a.output.display(),
        a.preset,
        a.seed,
        run.geometry.name,
        run.legs[0].accel.t_ns.last().copied().unwrap_or(0) as f64 * 1e-9,
        run.legs[0].accel.len(),
        run.legs[0].encoder.len(),
        run.tracker
            .as_ref()
            .map_or(0, strut_kf::hexapod::run::PoseStream::len),
        stats.messages,
        t0.elapsed().as_secs_f64()
    );
    Ok(Outcome::Ok)
}

/// Arguments of `strut hexapod-calibrate`.
#[derive(Debug, Args)]
pub struct HexapodCalibrateArgs {
    /// A hexapod calibration run with its 6-DoF tracker (MCAP).
    #[arg(value_name = "RUN.mcap")]
    pub input: PathBuf,
    /// Folder for `leg1.json` … `leg6.json` (for `strut fuse HEXAPOD.mcap --config DIR`).
    #[arg(short, long, value_name = "DIR")]
    pub output: PathBuf,
    /// Most filter passes of each leg's search.
    #[arg(long, default_value_t = strut_io::hexapod::LEG_EVALUATIONS, value_name = "N")]
    pub max_evaluations: usize,
}

/// Runs `hexapod-calibrate`.
pub fn calibrate(a: &HexapodCalibrateArgs) -> CmdResult {
    let run = read_hexapod(&a.input)?;
    let t0 = Instant::now();
    let source = a.input.display().to_string();
    let cal = calibrate_hexapod(&run, &source, a.max_evaluations)?;
    let configs = &cal.legs;
    write_leg_configs(&a.output, configs)?;
    for (i, c) in configs.iter().enumerate() {
        let rec = c.calibration.as_ref();
        eprintln!(
            "leg{}: std {} µm, 2σ coverage {}, model error {:.2} µm, latency {:.2} ms",
            i + 1,
            rec.and_then(|r| r.position_std_m)
                .map_or_else(|| "–".to_owned(), |s| format!("{:.2}", s * 1e6)),
            rec.and_then(|r| r.coverage_2sigma)
                .map_or_else(|| "–".to_owned(), |s| format!("{s:.3}")),
            c.fusion.model_error_m * 1e6,
            c.encoder_latency_s.unwrap_or(0.0) * 1e3
        );
    }
    eprintln!("{}", pose_fit_line(&cal.pose_fit));
    eprintln!(
        "wrote {}/leg1.json … leg6.json in {:.1} s",
        a.output.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(Outcome::Ok)
}

/// One line on the pose fit of a hexapod calibration (`hexapod-calibrate`, `demo --hexapod`).
fn pose_fit_line(f: &PoseFit) -> String {
    format!(
        "Pose fit of the legs' model errors: shared {:.2} µm (mean over the legs), their own ×{:.3}; {:.1} % of {} calibration poses within χ²₃ 95 % against the tracker (its noise {:.2} µm, {:.2} µrad in the distance)",
        f.shared_m.iter().sum::<f64>() / 6.0 * 1e6,
        f.factor,
        f.within_chi2_95 * 100.0,
        f.poses,
        f.tracker_position_sigma_m * 1e6,
        f.tracker_angle_sigma_rad * 1e6
    )
}

fn errors_line(name: &str, e: &ToolErrors) -> String {
    let mut s = format!(
        "{name}: tool point {:.2} µm RMS, orientation {:.2} µrad RMS over {} poses",
        e.position_rms_m * 1e6,
        e.orientation_rms_rad * 1e6,
        e.count
    );
    if e.within_chi2_95.is_finite() {
        let _ = write!(s, "; {:.1} % within χ²₃ 95 %", e.within_chi2_95 * 100.0);
    }
    s
}

/// `strut fuse` of a hexapod file: `--config DIR` with the six leg files.
pub fn fuse_file(a: &FuseArgs, input: &Path) -> CmdResult {
    let dir = Path::new(&a.config);
    if !dir.is_dir() {
        return Err(CliError::usage(format!(
            "{} is a hexapod file: --config must be a folder with leg1.json … leg6.json (strut hexapod-calibrate CALIBRATION.mcap -o DIR), got {:?}",
            input.display(),
            a.config
        )));
    }
    let configs = read_leg_configs(dir)?;
    let opts = HexapodWriteOptions {
        writer: writer_options(a.write.compression.into(), a.write.block, None),
        ..HexapodWriteOptions::default()
    };
    let est = fuse_hexapod_file(input, &configs, &a.output, &opts)?;
    let run = read_hexapod(input)?;
    let latency = report_latency_s(&configs);
    let r = hexapod_report(&run, &est, latency);
    if a.json {
        let tool = |e: &Option<ToolErrors>| {
            e.map(|e| {
                serde_json::json!({
                    "poses": e.count,
                    "position_rms_m": num(e.position_rms_m),
                    "orientation_rms_rad": num(e.orientation_rms_rad),
                    "within_chi2_95": num(e.within_chi2_95),
                })
            })
        };
        let flagged: serde_json::Map<String, serde_json::Value> = pose_flags::NAMES
            .iter()
            .zip(r.flagged)
            .map(|(n, c)| ((*n).to_owned(), c.into()))
            .collect();
        println!(
            "{}",
            serde_json::json!({
                "input": input.display().to_string(),
                "output": a.output.display().to_string(),
                "poses": r.poses,
                "flagged": flagged,
                "fused": tool(&r.fused),
                "encoder_only": tool(&r.encoder_only),
            })
        );
    } else {
        println!(
            "{}: hexapod, {} poses written to {} ({} leg_degraded, {} leg_missing, {} fk_failed)",
            input.display(),
            r.poses,
            a.output.display(),
            r.flagged[0],
            r.flagged[1],
            r.flagged[2]
        );
        if let Some(e) = &r.encoder_only {
            println!("  {}", errors_line("FK of the encoders alone", e));
        }
        if let Some(e) = &r.fused {
            println!("  {}", errors_line("FK of the fused legs", e));
        }
    }
    Ok(Outcome::Ok)
}

fn cell(s: Summary, scale: f64) -> String {
    format!("{:.2} ± {:.2}", s.mean * scale, s.ci95 * scale)
}

/// The table as markdown.
pub fn table_markdown(t: &HexapodTable) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Legs calibrated on {} seed {}; mean ± 95 % CI over seeds of each run's RMS tool-point error against the true pose (first {SKIP_S} s left out).\n",
        t.calibrated_on.0, t.calibrated_on.1
    );
    let _ = writeln!(s, "{}.\n", pose_fit_line(&t.pose_fit));
    let _ = writeln!(
        s,
        "| preset | seeds | encoder-only FK position µm | fused FK position µm | ratio | encoder-only orientation µrad | fused orientation µrad | fused within χ²₃ 95 % |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for r in &t.rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.1}× | {} | {} | {:.1} % |",
            r.preset,
            r.seeds.len(),
            cell(r.encoder_position_m, 1e6),
            cell(r.fused_position_m, 1e6),
            r.encoder_position_m.mean / r.fused_position_m.mean,
            cell(r.encoder_orientation_rad, 1e6),
            cell(r.fused_orientation_rad, 1e6),
            r.within_chi2_95 * 100.0
        );
    }
    s
}

/// `strut demo --hexapod`: the tool-point table over seeds on both hexapod presets, legs
/// calibrated once on `hexapod-gough` seed `--calibration-seed`, and the pose-error plot.
pub fn demo(a: &DemoArgs) -> CmdResult {
    let t0 = Instant::now();
    let seeds: Vec<u64> = (0..a.seeds).collect();
    eprintln!(
        "strut demo --hexapod: legs calibrated on hexapod-gough seed {}, {} seeds on {} …",
        a.calibration_seed,
        a.seeds,
        PRESET_NAMES.join(" and ")
    );
    let table = strut_eval::hexapod::hexapod_table(
        ("hexapod-gough", a.calibration_seed),
        &PRESET_NAMES,
        &seeds,
        strut_io::hexapod::LEG_EVALUATIONS,
        &mut |p, s, r| {
            eprintln!(
                "  {p} seed {s}: encoder-only {:.2} µm, fused {:.2} µm",
                r.encoder.position_rms_m * 1e6,
                r.fused.position_rms_m * 1e6
            );
        },
    )?;
    let md = table_markdown(&table);
    println!("{md}");
    std::fs::create_dir_all(&a.out).map_err(io(&a.out, "cannot create the output folder"))?;
    let md_path = a.out.join("hexapod_table.md");
    std::fs::write(&md_path, &md).map_err(io(&md_path, "cannot write"))?;

    // The pose-error plot of the first seed on the first preset.
    let run = simulate_hexapod(&preset(PRESET_NAMES[0])?, 0)?;
    let configs = configs_of(&table.calibrations);
    let fused = fuse(&run, &configs)?;
    let fused: Vec<_> = fused
        .iter()
        .map(|p| (p.t_ns, p.pose, Some(p.covariance)))
        .collect();
    let enc: Vec<_> = encoder_only_poses(&run, configs[0].1)
        .map_err(crate::common::core("encoder-only FK"))?
        .into_iter()
        .filter_map(|(t, p)| p.map(|p| (t, p, None)))
        .collect();
    let series = |poses: &[_]| -> Result<Vec<(f64, f64, f64)>, CliError> {
        Ok(tool_error_series(&run, poses, 0.0)
            .map_err(crate::common::core("tool-point errors"))?
            .iter()
            .map(|e| {
                let n = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                (
                    e.t_ns as f64 * 1e-9,
                    n(e.position_m) * 1e6,
                    n(e.rotation_rad) * 1e6,
                )
            })
            .collect())
    };
    let (se, sf) = (series(&enc)?, series(&fused)?);
    let csv_path = a.out.join("hexapod_pose_error.csv");
    let mut csv = String::from("source,t_s,position_error_um,orientation_error_urad\n");
    for (name, s) in [("encoder_only", &se), ("fused", &sf)] {
        for (t, p, o) in s {
            let _ = writeln!(csv, "{name},{t:.6},{p:.4},{o:.4}");
        }
    }
    std::fs::write(&csv_path, csv).map_err(io(&csv_path, "cannot write"))?;
    let curve = |name, colour, s: &[(f64, f64, f64)], pick: fn(&(f64, f64, f64)) -> f64| Curve {
        name,
        colour,
        points: thin(s.iter().map(|x| (x.0, pick(x))).collect(), 4000),
    };
    let blue = RGBColor(31, 119, 180);
    let orange = RGBColor(255, 127, 14);
    let svg_path = a.out.join("hexapod_pose_error.svg");
    svg(
        &svg_path,
        &[
            Panel {
                title: "tool-point position error, hexapod-gough seed 0",
                x_label: "t (s)",
                y_label: "|p − p_true| (µm)",
                curves: vec![
                    curve("FK of the encoders alone", orange, &se, |x| x.1),
                    curve("FK of the fused legs", blue, &sf, |x| x.1),
                ],
            },
            Panel {
                title: "orientation error",
                x_label: "t (s)",
                y_label: "|log(R R_trueᵀ)| (µrad)",
                curves: vec![
                    curve("FK of the encoders alone", orange, &se, |x| x.2),
                    curve("FK of the fused legs", blue, &sf, |x| x.2),
                ],
            },
        ],
    )?;
    eprintln!(
        "wrote {}, {} and {} in {:.1} s",
        md_path.display(),
        csv_path.display(),
        svg_path.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(Outcome::Ok)
}
