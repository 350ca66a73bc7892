//! Diagnostic of the hexapod pose σ (docs/hexapod.md, "The pose fit"): the legs calibrated
//! once on `hexapod-gough` seed `CAL_SEED` (with the pose fit), then on each scored run the
//! tool-point error against the truth per axis (mean, RMS) beside the reported σ, the share
//! within χ²₃'s 95 % bound, and the legs' errors against the true lengths (mean, RMS, and
//! their uncentred correlation).
//! `cargo run --release -p strut-eval --example hexapod_cov -- CAL_SEED PRESET SEEDS...`.

use strut_kf::hexapod::fusion::tool_point;
use strut_kf::hexapod::run::{TRACKER_MAX_GAP_NS, interpolate_pose};
use strut_sim::hexapod::{preset, simulate_hexapod};

#[allow(clippy::too_many_lines)] // a diagnostic printout, read top to bottom
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let cal_seed: u64 = args.first().map_or(Ok(1000), |s| s.parse())?;
    let name = args.get(1).map_or("hexapod-gough-b", String::as_str);
    let seeds: Vec<u64> = args
        .iter()
        .skip(2)
        .map(|s| s.parse())
        .collect::<Result<_, _>>()?;
    let cals = strut_eval::hexapod::calibrate_preset("hexapod-gough", cal_seed, 120)?;
    let f = cals.pose_fit;
    println!(
        "pose fit x{:.3} ({:.3} of {}), shared {:?} um",
        f.factor,
        f.within_chi2_95,
        f.poses,
        f.shared_m.map(|x| x * 1e6)
    );
    for c in &cals.legs {
        println!(
            "  leg model error {:.2} µm, std {:?}",
            c.config.model_error_m * 1e6,
            c.position_std_m.map(|x| x * 1e6)
        );
    }
    let configs = strut_eval::hexapod::configs_of(&cals.legs);
    for seed in seeds {
        let run = simulate_hexapod(&preset(name)?, seed)?;
        let kin = run.geometry.kinematics()?;
        let truth = run.truth.clone().ok_or("no truth")?;
        let poses = strut_eval::hexapod::fuse(&run, &configs)?;
        let tcp = run.geometry.tool_offset_m;
        let mut n: f64 = 0.0;
        let (mut me, mut se, mut ss) = ([0.0_f64; 3], [0.0_f64; 3], [0.0_f64; 3]);
        let (mut lm, mut ls) = ([0.0_f64; 6], [[0.0_f64; 6]; 6]);
        let mut lsig = [0.0_f64; 6];
        let mut inside = 0.0;
        for p in &poses {
            if p.t_ns < 500_000_000 {
                continue;
            }
            let Some(tp) = interpolate_pose(&truth, p.t_ns, TRACKER_MAX_GAP_NS) else {
                continue;
            };
            let (x, s3) = tool_point(&p.pose, &p.covariance, &tcp);
            let (y, _) = tool_point(&tp, &(p.covariance * 0.0), &tcp);
            let e = [x[0] - y[0], x[1] - y[1], x[2] - y[2]];
            if let Some(inv) = s3.try_inverse() {
                let mut d = 0.0;
                for a in 0..3 {
                    for b in 0..3 {
                        d += e[a] * inv[(a, b)] * e[b];
                    }
                }
                if d <= 7.814_727_9 {
                    inside += 1.0;
                }
            }
            for k in 0..3 {
                me[k] += e[k];
                se[k] += e[k] * e[k];
                ss[k] += s3[(k, k)];
            }
            let lt = kin.leg_lengths(&tp)?;
            let el: [f64; 6] = core::array::from_fn(|i| {
                run.geometry.home_length_m[i] + p.legs[i].position_m - lt[i]
            });
            for i in 0..6 {
                lm[i] += el[i];
                lsig[i] += p.legs[i].sigma_position_m.powi(2);
                for j in 0..6 {
                    ls[i][j] += el[i] * el[j];
                }
            }
            n += 1.0;
        }
        println!(
            "{name} seed {seed}: {n} poses, {:.3} within 7.81",
            inside / n
        );
        for k in 0..3 {
            println!(
                "  axis {k}: mean {:+.2} µm, RMS {:.2} µm, RMS σ {:.2} µm",
                me[k] / n * 1e6,
                (se[k] / n).sqrt() * 1e6,
                (ss[k] / n).sqrt() * 1e6
            );
        }
        for i in 0..6 {
            let corr: Vec<String> = (0..6)
                .map(|j| format!("{:+.2}", ls[i][j] / (ls[i][i] * ls[j][j]).sqrt()))
                .collect();
            println!(
                "  leg{}: mean {:+.2} µm, RMS {:.2} µm, RMS σ {:.2} µm, corr {}",
                i + 1,
                lm[i] / n * 1e6,
                (ls[i][i] / n).sqrt() * 1e6,
                (lsig[i] / n).sqrt() * 1e6,
                corr.join(" ")
            );
        }
    }
    Ok(())
}
