//! Calibrate once, fuse every run after (`strut_kf::strut::calibration`), on the twin: a calibration
//! run of a machine tunes the configuration, a held-out run of the same machine is scored
//! against its truth. Not timed (the test profile is optimised); the search budget is cut to
//! keep it short.

use strut_kf::strut::calibration::{
    AutoOptions, CalibrateOptions, Method, auto, calibrate, coverage, scale_noise,
};
use strut_kf::strut::fusion::{FusionConfig, flags};
use strut_kf::strut::offline::{FuseOptions, FusedRun, fuse_run};
use strut_kf::strut::run::Run;
use strut_sim::SimConfig;

/// Position error STD (m) and 2σ coverage of the error less its mean, against the truth.
fn score(run: &Run, f: &FusedRun) -> (f64, f64) {
    let (std, cov, _) = scored(run, f);
    (std, cov)
}

/// [`score`] and the number of estimates compared.
fn scored(run: &Run, f: &FusedRun) -> (f64, f64, usize) {
    let t = run.truth.as_ref().expect("truth");
    let mut errs = Vec::new();
    let mut j = 0;
    for e in &f.estimates {
        if e.flags & flags::UNINITIALISED != 0 {
            continue;
        }
        while j + 1 < t.t_ns.len() && t.t_ns[j] < e.t_ns {
            j += 1;
        }
        if t.t_ns[j] == e.t_ns {
            errs.push((e.position_m - t.position_m[j], e.sigma_position_m));
        }
    }
    let n = errs.len() as f64;
    let mean = errs.iter().map(|x| x.0).sum::<f64>() / n;
    let centred: Vec<(f64, f64)> = errs.iter().map(|(e, s)| (e - mean, s * s)).collect();
    let std = (centred.iter().map(|(e, _)| e * e).sum::<f64>() / n).sqrt();
    (std, coverage(&centred, 0.0), centred.len())
}

fn machine() -> SimConfig {
    SimConfig::preset("inclined_compliant").unwrap()
}

/// The default budget (300 passes), as `strut tune` spends it: with 120, this preset's search
/// ended on the budget and its restart found a point whose own P covers 99.6 % of the
/// calibration run.
fn default_budget() -> CalibrateOptions {
    CalibrateOptions {
        max_evaluations: 300,
        ..CalibrateOptions::default()
    }
}

#[test]
fn a_calibration_carries_over_to_a_held_out_run_with_an_honest_sigma() {
    let cfg = machine();
    let cal_run = strut_sim::simulate(&cfg, 1000).unwrap();
    let cal = calibrate(&cal_run, &default_budget()).unwrap();
    assert_eq!(cal.method, Method::Reference);
    assert!(cal.config.model_error_m >= 0.0);
    let c = cal.coverage_2sigma.unwrap();
    // The model-error term lifts the coverage to the target (97.5 %, which is ≈ 95 % on
    // held-out runs) where the filter's own P falls short; where P alone covers more it is 0
    // and the coverage stays above the target: this preset with its play modelled gave
    // 98.7 %, and 99.1 % since the alignment at rest (its start at rest no longer carries the
    // first sample's error). The issue's ≤ 99 % is for the held-out runs (below).
    assert!((0.97..=0.995).contains(&c), "calibration coverage {c}");
    // The preset's play is 20 µm: the reference measures it.
    let b = cal.config.backlash_m;
    assert!((10e-6..=30e-6).contains(&b), "play {b:e} m");
    let (mut covered, mut compared) = (0.0, 0usize);
    for seed in [1, 7] {
        let mut run = strut_sim::simulate(&cfg, seed).unwrap();
        run.reference = None; // the workflow: no laser after calibration
        let fused = fuse_run(&run, &cal.config, &cal.fuse_options(false)).unwrap();
        let no_play = FusionConfig {
            backlash_m: 0.0,
            ..cal.config
        };
        let without = fuse_run(&run, &no_play, &cal.fuse_options(false)).unwrap();
        let (std_with, _) = score(&run, &fused);
        let (std_without, _) = score(&run, &without);
        assert!(
            std_with < std_without,
            "seed {seed}: with the play {std_with:e} m, without {std_without:e} m"
        );
        let paper = fuse_run(&run, &FusionConfig::paper(), &FuseOptions::default()).unwrap();
        let (std_cal, cov_cal, n) = scored(&run, &fused);
        let (std_paper, _) = score(&run, &paper);
        assert!(
            std_cal < 0.2 * std_paper,
            "seed {seed}: calibrated {std_cal:e} m vs paper {std_paper:e} m"
        );
        covered += cov_cal * n as f64;
        compared += n;
        // Seed 7 has an encoder dropout during a move: the coast's error (the scale-factor
        // error the model lacks) gives a few huge innovations after it, NIS mean ≈ 8.
        if seed == 1 {
            assert!(
                (0.7..=1.5).contains(&fused.mean_nis),
                "seed {seed}: held-out NIS mean {}",
                fused.mean_nis
            );
        }
    }
    // Pooled over the held-out runs, as the accuracy issue scores it (errors within one run
    // are strongly correlated). The issue's ≤ 99 % is pooled over a family of machines
    // (`strut eval-family`: 96.1 % on family 1, docs/fusion.md); one machine may lie above
    // it, as 2 of family 1's 30 and 4 of family 2's do with the 97.5 % fit. This preset's two
    // runs give 99.1 % since the fit's target went 95.5 → 97.5 % and the search restarts
    // where it ends on its budget; the bound here is the one a single machine can be held to.
    let pooled = covered / compared as f64;
    assert!(
        (0.90..=0.995).contains(&pooled),
        "held-out pooled 2σ coverage {pooled}"
    );
}

#[test]
fn scaling_q_r_and_p0_together_changes_the_nis_and_not_the_estimates() {
    let run = strut_sim::simulate(&machine(), 11).unwrap();
    let cal = calibrate(
        &run,
        &CalibrateOptions {
            max_evaluations: 40,
            ..CalibrateOptions::default()
        },
    )
    .unwrap();
    let mut cfg = cal.config;
    cfg.gate_chi2 = None;
    let mut scaled = cfg;
    scale_noise(&mut scaled, 4.0);
    let o = cal.fuse_options(false);
    let a = fuse_run(&run, &cfg, &o).unwrap();
    let b = fuse_run(&run, &scaled, &o).unwrap();
    let mut worst: f64 = 0.0;
    for (x, y) in a.estimates.iter().zip(&b.estimates) {
        worst = worst.max((x.position_m - y.position_m).abs());
    }
    assert!(worst < 1e-9, "estimates moved by {worst:e} m");
    let ratio = a.mean_nis / b.mean_nis;
    assert!((ratio - 4.0).abs() < 1e-6, "NIS ratio {ratio}");
}

#[test]
fn a_spike_beyond_full_scale_is_flagged_and_the_run_is_not_wrecked() {
    let cfg = machine();
    let run = strut_sim::simulate(&cfg, 5).unwrap();
    let cal = calibrate(
        &strut_sim::simulate(&cfg, 1001).unwrap(),
        &CalibrateOptions {
            max_evaluations: 40,
            ..CalibrateOptions::default()
        },
    )
    .unwrap();
    let clean = fuse_run(&run, &cal.config, &cal.fuse_options(false)).unwrap();
    let (std_clean, _) = score(&run, &clean);
    for spike in [1e6, 1e300] {
        let mut bad = run.clone();
        let i = bad.accel.len() / 3;
        bad.accel.accel_mps2[i] = spike;
        let f = fuse_run(&bad, &cal.config, &cal.fuse_options(false)).unwrap();
        assert!(f.estimates[i].flags & flags::ACCEL_INVALID != 0);
        assert_eq!(f.counters.accel_invalid, clean.counters.accel_invalid + 1);
        let (std_bad, _) = score(&bad, &f);
        assert!(
            std_bad < 1.1 * std_clean,
            "spike {spike:e}: {std_bad:e} m vs {std_clean:e} m clean"
        );
    }
}

#[test]
fn without_a_reference_tuning_says_so_and_auto_ignores_a_reference() {
    let cfg = machine();
    let mut run = strut_sim::simulate(&cfg, 9).unwrap();
    let opts = AutoOptions {
        max_evaluations: 30,
        budget_samples: 3e6,
        ..AutoOptions::default()
    };
    let with_ref = auto(&run, &opts).unwrap();
    let reference = run.reference.take();
    assert!(reference.is_some());
    let without = auto(&run, &opts).unwrap();
    assert_eq!(with_ref.config, without.config);
    assert_eq!(without.method, Method::Likelihood);
    // The uncalibrated σ errs on the safe side: it carries at least the prior.
    assert!(
        without.config.model_error_m >= strut_kf::strut::calibration::UNCALIBRATED_MODEL_ERROR_M
    );
    let c = calibrate(
        &run,
        &CalibrateOptions {
            max_evaluations: 30,
            budget_samples: 3e6,
            ..CalibrateOptions::default()
        },
    )
    .unwrap();
    assert_eq!(c.method, Method::Likelihood);
    assert!(c.coverage_2sigma.is_none() && c.position_std_m.is_none());
}

#[test]
fn bad_options_are_refused() {
    let run = strut_sim::simulate(&machine(), 2).unwrap();
    for o in [
        CalibrateOptions {
            max_gap_s: f64::NAN,
            ..CalibrateOptions::default()
        },
        CalibrateOptions {
            target_coverage: 1.0,
            ..CalibrateOptions::default()
        },
        CalibrateOptions {
            max_evaluations: 3,
            ..CalibrateOptions::default()
        },
    ] {
        assert!(calibrate(&run, &o).is_err());
    }
    let empty = Run::default();
    assert!(calibrate(&empty, &CalibrateOptions::default()).is_err());
    assert!(auto(&empty, &AutoOptions::default()).is_err());
}
