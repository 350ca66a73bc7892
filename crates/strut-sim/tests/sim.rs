//! Integration tests of the simulator: noise statistics, structural errors, raw-integration
//! drift, determinism, configuration errors.

use strut_kf::sensor::accel::{AccelErrorModel, AccelNoise, AxisConditions};
use strut_kf::sensor::allan::{Taus, oadev};
use strut_kf::sensor::integrate::{Grid, Rule, double_integrate};
use strut_kf::strut::run::{Run, ns_to_s};
use strut_sim::motion::{Move, ProfileKind, Segment, Trajectory};
use strut_sim::sensors::ZERO_CELSIUS_K;
use strut_sim::structure::{Backlash, Compliance, PitchError, Structure, ThermalGrowth};
use strut_sim::{SimConfig, SimError, simulate};

/// The paper's encoder step, m (5 mm / 1500).
const STEP_M: f64 = 5e-3 / 1500.0;
/// Slack on top of half a count for floating-point rounding, m.
const EPS_M: f64 = 1e-12;

fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0);
    (m, v.sqrt())
}

/// A static run (strut at home) of `duration_s` with the given accelerometer model.
fn static_config(model: AccelErrorModel<f64>, rate_hz: f64, duration_s: f64) -> SimConfig {
    let mut c = SimConfig::preset("ideal").unwrap();
    c.trajectory = Trajectory::new();
    c.settle_time_s = duration_s;
    c.accel.model = model;
    c.accel.timing.rate_hz = rate_hz;
    c.encoder.timing.rate_hz = 10.0;
    c.laser.enabled = false;
    c
}

#[test]
fn accel_sigma_bias_and_white_adev_match_config() {
    let rate: f64 = 1000.0;
    let density = 0.3 / rate.sqrt(); // σ = 0.3 m/s² a sample, the paper's figure
    let model = AccelErrorModel {
        bias_mps2: 0.04,
        noise: AccelNoise {
            white_density_mps2_per_rthz: density,
            ..AccelNoise::zero()
        },
        ..AccelErrorModel::ideal()
    };
    let run = simulate(&static_config(model, rate, 200.0), 11).unwrap();
    let a = &run.accel.accel_mps2;
    assert!(run.accel.valid.iter().all(|&v| v));
    let n = a.len() as f64;
    let (m, s) = mean_std(a);
    // σ of the sample σ is σ/√(2n); of the mean σ/√n. 5 σ bounds.
    assert!(
        (s - 0.3).abs() < 5.0 * 0.3 / (2.0 * n).sqrt() + 1e-4,
        "sigma {s}"
    );
    assert!((m - 0.04).abs() < 5.0 * 0.3 / n.sqrt(), "bias {m}");
    let adev = oadev(a, rate, Taus::Given(&[0.01, 0.1, 1.0, 10.0])).unwrap();
    for p in &adev {
        let expect = density / p.tau_s.sqrt();
        // edf of white FM overlapping ADEV ≈ 1.5·N/m; 4 σ of the χ² spread.
        let edf = 1.5 * n / p.m as f64;
        let tol = 4.0 / (2.0 * edf).sqrt();
        assert!(
            (p.adev / expect - 1.0).abs() < tol,
            "tau {} adev {} expect {expect} tol {tol}",
            p.tau_s,
            p.adev
        );
    }
}

#[test]
fn accel_gauss_markov_adev_matches_closed_form() {
    let rate = 100.0;
    let (sigma, tc, density) = (0.05, 1.0, 0.002);
    let model = AccelErrorModel {
        noise: AccelNoise {
            white_density_mps2_per_rthz: density,
            bias_gm_sigma_mps2: sigma,
            bias_gm_corr_time_s: tc,
            bias_random_walk_mps2_per_rts: 0.0,
        },
        // A fine DAQ so quantisation does not enter.
        ..AccelErrorModel::ideal()
    };
    let mut c = static_config(model, rate, 4000.0);
    c.accel.daq_bits = 24;
    let run = simulate(&c, 5).unwrap();
    let a = &run.accel.accel_mps2;
    let taus = [0.2, 0.5, 1.0, 2.0, 4.0];
    let adev = oadev(a, rate, Taus::Given(&taus)).unwrap();
    for p in &adev {
        let u = p.tau_s / tc;
        // Allan variance of a first-order Gauss–Markov process plus white noise.
        let gm = sigma * sigma / (u * u) * (4.0 * (-u).exp() - (-2.0 * u).exp() + 2.0 * u - 3.0);
        let expect = (gm + density * density / p.tau_s).sqrt();
        assert!(
            (p.adev / expect - 1.0).abs() < 0.06,
            "tau {} adev {} expect {expect}",
            p.tau_s,
            p.adev
        );
    }
}

/// A config whose encoder and truth share stamps (1 kHz, no offset, no jitter), with
/// `structure`, over a trapezoidal back-and-forth move.
fn structure_config(structure: Structure) -> SimConfig {
    let mut c = SimConfig::preset("ideal").unwrap();
    c.structure = structure;
    c.trajectory = Trajectory::back_and_forth(
        Move {
            length_m: 0.2,
            v_max_mps: 0.1,
            a_max_mps2: 0.5,
            j_max_mps3: 5.0,
            profile: ProfileKind::Trapezoidal,
        },
        0.5,
        1,
    );
    c
}

/// (t_s, truth, encoder) at the shared stamps.
fn pairs(run: &Run) -> Vec<(f64, f64, f64)> {
    let truth = run.truth.as_ref().unwrap();
    assert_eq!(
        truth.t_ns, run.encoder.t_ns,
        "streams must share stamps here"
    );
    truth
        .t_ns
        .iter()
        .zip(&truth.position_m)
        .zip(&run.encoder.position_m)
        .map(|((&t, &x), &e)| (ns_to_s(t), x, e))
        .collect()
}

#[test]
fn rigid_encoder_equals_truth_within_half_a_count() {
    let run = simulate(&structure_config(Structure::rigid()), 3).unwrap();
    let p = pairs(&run);
    let worst = p.iter().map(|(_, x, e)| (x - e).abs()).fold(0.0, f64::max);
    assert!(worst <= STEP_M / 2.0 + EPS_M, "{worst}");
    // Quantisation is actually exercised (not all zero).
    assert!(worst > 0.3 * STEP_M);
    // And the same holds for the gao2007 preset with its structure switched off.
    let mut c = SimConfig::preset("gao2007").unwrap();
    c.structure = Structure::rigid();
    c.laser.timing.rate_hz = 1000.0;
    let run = simulate(&c, 4).unwrap();
    let worst = pairs(&run)
        .iter()
        .map(|(_, x, e)| (x - e).abs())
        .fold(0.0, f64::max);
    assert!(worst <= STEP_M / 2.0 + EPS_M, "{worst}");
}

#[test]
fn backlash_offsets_the_inward_moves_by_its_width() {
    let b = 20e-6;
    let mut st = Structure::rigid();
    st.backlash = Backlash {
        enabled: true,
        width_m: b,
    };
    let run = simulate(&structure_config(st), 3).unwrap();
    let p = pairs(&run);
    let truth = run.truth.as_ref().unwrap();
    let mut seen_in = 0;
    for (k, (_, x, e)) in p.iter().enumerate() {
        let d = x - e;
        let v = truth.velocity_mps[k];
        if v > 0.0 {
            assert!(d.abs() <= STEP_M / 2.0 + EPS_M, "outward {d}");
        } else if v < 0.0 {
            assert!((d - b).abs() <= STEP_M / 2.0 + EPS_M, "inward {d}");
            seen_in += 1;
        }
    }
    assert!(seen_in > 1000);
    // At rest after the return: the end stays b further out than the motor says.
    let (_, x, e) = p[p.len() - 1];
    assert!((x - e - b).abs() <= STEP_M / 2.0 + EPS_M);
}

#[test]
fn pitch_error_is_the_periodic_screw_error() {
    let pe = PitchError {
        enabled: true,
        amplitude_m: 4e-6,
        period_m: 5e-3,
        phase_rad: 0.3,
    };
    let mut st = Structure::rigid();
    st.pitch_error = pe;
    let run = simulate(&structure_config(st), 3).unwrap();
    let mut worst = 0.0_f64;
    let mut biggest = 0.0_f64;
    for (_, x, e) in pairs(&run) {
        // Evaluated at the true position instead of the motor's: |e'|·A = 2e-8 m at most.
        let model = pe.amplitude_m
            * ((2.0 * std::f64::consts::PI * x / pe.period_m + pe.phase_rad).sin()
                - pe.phase_rad.sin());
        worst = worst.max((x - e - model).abs());
        biggest = biggest.max((x - e).abs());
    }
    assert!(worst <= STEP_M / 2.0 + 3e-8, "{worst}");
    assert!(biggest > 4e-6, "{biggest}");
}

#[test]
fn thermal_growth_is_alpha_l_delta_t() {
    let mut c = structure_config(Structure::rigid());
    c.structure.thermal = ThermalGrowth {
        enabled: true,
        strut_length_m: 0.6,
        expansion_coeff_per_k: 11.5e-6,
    };
    c.environment.temp_rise_k = 20.0;
    c.environment.warmup_time_constant_s = 2.0;
    let run = simulate(&c, 3).unwrap();
    let mut worst = 0.0_f64;
    for (t, x, e) in pairs(&run) {
        let growth = 11.5e-6 * 0.6 * 20.0 * (1.0 - (-t / 2.0).exp());
        worst = worst.max((x - e - growth).abs());
    }
    assert!(worst <= STEP_M / 2.0 + EPS_M, "{worst}");
}

#[test]
fn compliance_lags_by_accel_over_omega_squared() {
    let fn_hz = 20.0;
    let mut st = Structure::rigid();
    st.compliance = Compliance {
        enabled: true,
        natural_freq_hz: fn_hz,
        damping_ratio: 0.7,
    };
    let mut c = structure_config(st);
    // A long constant-acceleration phase: 0.3 m/s at 0.5 m/s² takes 0.6 s.
    c.trajectory = Trajectory::new()
        .then(Segment::Dwell { duration_s: 0.5 })
        .then(Segment::Move(Move {
            length_m: 0.3,
            v_max_mps: 0.3,
            a_max_mps2: 0.5,
            j_max_mps3: 5.0,
            profile: ProfileKind::Trapezoidal,
        }))
        .then(Segment::Dwell { duration_s: 0.5 });
    let run = simulate(&c, 3).unwrap();
    let w = 2.0 * std::f64::consts::PI * fn_hz;
    let lag = 0.5 / (w * w);
    let p = pairs(&run);
    // 0.3 s into the acceleration phase the transient has decayed by e^{-ζω·0.3} = e^{-26}.
    for (t, x, e) in p.iter().filter(|(t, _, _)| (0.8..1.1).contains(t)) {
        assert!(
            (e - x - lag).abs() <= STEP_M / 2.0 + 1e-3 * lag,
            "t {t}: {} vs {lag}",
            e - x
        );
    }
    // Settled at the end.
    let (_, x, e) = p[p.len() - 1];
    assert!((x - e).abs() <= STEP_M / 2.0 + 1e-9);
}

/// Raw and pre-corrected double integration of a gao2007 run: (STD, max |error|) in m.
fn gao_drift(seed: u64) -> ((f64, f64), (f64, f64)) {
    let c = SimConfig::preset("gao2007").unwrap();
    let run = simulate(&c, seed).unwrap();
    let truth = run.truth.as_ref().unwrap();
    let dt = 1.0 / c.accel.timing.rate_hz;
    let n = run.accel.len();
    let mut v = vec![0.0; n];
    let mut p = vec![0.0; n];
    let err = |p: &[f64]| {
        let e: Vec<f64> = p
            .iter()
            .zip(&truth.position_m)
            .map(|(a, b)| a - b)
            .collect();
        let (_, s) = mean_std(&e);
        (s, e.iter().fold(0.0_f64, |m, x| m.max(x.abs())))
    };
    double_integrate(
        &run.accel.accel_mps2,
        Grid::Uniform { dt_s: dt },
        0.0,
        0.0,
        Rule::Trapezoid,
        &mut v,
        &mut p,
    )
    .unwrap();
    let raw = err(&p);
    // Pre-correction with the known predictable errors (the core's inverse model, eq. (2)).
    let model = c.accel.model;
    let corrected: Vec<f64> = run
        .accel
        .t_ns
        .iter()
        .zip(&run.accel.accel_mps2)
        .map(|(&t, &a)| {
            let cond = AxisConditions {
                cross_y_mps2: 0.0,
                cross_z_mps2: c.accel.cross_z_mps2(),
                temperature_k: c.environment.temp_c(ns_to_s(t)) + ZERO_CELSIUS_K,
            };
            model.correct(a, &cond, 0.0).unwrap()
        })
        .collect();
    double_integrate(
        &corrected,
        Grid::Uniform { dt_s: dt },
        0.0,
        0.0,
        Rule::Trapezoid,
        &mut v,
        &mut p,
    )
    .unwrap();
    (raw, err(&p))
}

#[test]
fn gao2007_raw_double_integration_drifts_tens_of_mm() {
    let seeds = 20;
    let (mut raw_std, mut raw_max, mut cor_std, mut cor_max) = (0.0, 0.0, 0.0, 0.0);
    for seed in 0..seeds {
        let ((rs, rm), (cs, cm)) = gao_drift(seed);
        raw_std += rs / f64::from(seeds as u32);
        raw_max += rm / f64::from(seeds as u32);
        cor_std += cs / f64::from(seeds as u32);
        cor_max += cm / f64::from(seeds as u32);
    }
    let ((rs, rm), (cs, cm)) = gao_drift(2007);
    eprintln!(
        "gao2007 seed 2007: raw STD {:.1} mm max {:.1} mm; pre-corrected STD {:.1} mm max {:.1} mm",
        rs * 1e3,
        rm * 1e3,
        cs * 1e3,
        cm * 1e3
    );
    eprintln!(
        "gao2007 mean of seeds 0..{seeds}: raw STD {:.1} mm max {:.1} mm; pre-corrected STD {:.1} mm max {:.1} mm",
        raw_std * 1e3,
        raw_max * 1e3,
        cor_std * 1e3,
        cor_max * 1e3
    );
    // Tens of millimetres raw (the paper: 40 mm STD), less after pre-correction (16 mm).
    assert!((0.02..0.08).contains(&raw_std), "raw STD {raw_std}");
    assert!(
        (0.005..0.03).contains(&cor_std),
        "pre-corrected STD {cor_std}"
    );
    assert!(cor_std < 0.7 * raw_std);
}

#[test]
fn truth_is_self_consistent() {
    // Double integrating the truth acceleration reproduces the truth position (compliance on).
    let c = SimConfig::preset("gao2007").unwrap();
    let run = simulate(&c, 1).unwrap();
    let truth = run.truth.as_ref().unwrap();
    let n = truth.t_ns.len();
    let mut v = vec![0.0; n];
    let mut p = vec![0.0; n];
    double_integrate(
        &truth.accel_mps2,
        Grid::Uniform { dt_s: 1e-3 },
        0.0,
        0.0,
        Rule::Simpson,
        &mut v,
        &mut p,
    )
    .unwrap();
    let worst = p
        .iter()
        .zip(&truth.position_m)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let worst_v = v
        .iter()
        .zip(&truth.velocity_mps)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "position {worst}");
    assert!(worst_v < 1e-6, "velocity {worst_v}");
}

fn bits(run: &Run) -> Vec<u64> {
    let mut out = Vec::new();
    out.extend(run.accel.t_ns.iter().copied());
    out.extend(run.accel.accel_mps2.iter().map(|x| x.to_bits()));
    out.extend(run.accel.valid.iter().map(|&b| u64::from(b)));
    out.extend(run.encoder.t_ns.iter().copied());
    out.extend(run.encoder.position_m.iter().map(|x| x.to_bits()));
    out.extend(run.encoder.valid.iter().map(|&b| u64::from(b)));
    let r = run.reference.as_ref().unwrap();
    out.extend(r.t_ns.iter().copied());
    out.extend(r.position_m.iter().map(|x| x.to_bits()));
    let t = run.truth.as_ref().unwrap();
    out.extend(t.position_m.iter().map(|x| x.to_bits()));
    out.extend(t.accel_mps2.iter().map(|x| x.to_bits()));
    out
}

#[test]
fn same_seed_is_bit_identical_and_different_seed_differs() {
    for name in strut_sim::presets::NAMES {
        let c = SimConfig::preset(name).unwrap();
        let a = simulate(&c, 77).unwrap();
        let b = simulate(&c, 77).unwrap();
        assert_eq!(bits(&a), bits(&b), "{name}");
        assert_eq!(a.metadata, b.metadata);
        assert_eq!(a.truth, b.truth);
        if name != "ideal" {
            let d = simulate(&c, 78).unwrap();
            let differ = a
                .accel
                .accel_mps2
                .iter()
                .zip(&d.accel.accel_mps2)
                .filter(|(x, y)| x.to_bits() != y.to_bits())
                .count();
            assert!(differ > a.accel.len() / 2, "{name}: {differ}");
            assert_eq!(d.meta("sim.seed"), Some("78"));
        }
    }
}

#[test]
fn inclined_preset_has_gravity_and_slow_encoder() {
    let c = SimConfig::preset("inclined_compliant").unwrap();
    let run = simulate(&c, 9).unwrap();
    run.validate().unwrap();
    let dur: f64 = run.meta("sim.duration_s").unwrap().parse().unwrap();
    let expect_acc = (dur * 5000.0).floor() as usize + 1;
    assert_eq!(run.accel.len(), expect_acc);
    assert!(run.encoder.len() * 9 < run.accel.len());
    assert!(
        run.encoder.valid.iter().any(|v| !v),
        "encoder dropouts expected"
    );
    // At rest during the first 0.3 s dwell, the mean output is the predictable offset of the
    // core's model: K_sf·(g·sin 30° + S_z·g·cos 30° + e_SF) + b.
    let cond = AxisConditions {
        cross_y_mps2: 0.0,
        cross_z_mps2: c.accel.cross_z_mps2(),
        temperature_k: c.environment.start_temp_c + ZERO_CELSIUS_K,
    };
    let offset = c.accel.model.measure(0.0, &cond, 0.0).unwrap();
    assert!(offset > 4.9 && offset < 5.2, "{offset}");
    let rest: Vec<f64> = run
        .accel
        .t_ns
        .iter()
        .zip(&run.accel.accel_mps2)
        .zip(&run.accel.valid)
        .filter(|((t, _), v)| **v && ns_to_s(**t) < 0.29)
        .map(|((_, a), _)| *a)
        .collect();
    let (m, s) = mean_std(&rest);
    // Gauss–Markov drift σ 0.005 is part of the offset here.
    assert!(
        (m - offset).abs() < 4.0 * s / (rest.len() as f64).sqrt() + 0.02,
        "{m}"
    );
    assert!(run.accel.temperature_c.is_some());
    // Encoder latency: the count stamped t is the motor position at t − 1 ms.
    assert_eq!(run.meta("encoder.latency_s"), Some("0.001"));
}

#[test]
fn metadata_records_preset_seed_and_config() {
    let c = SimConfig::preset("gao2007").unwrap();
    let run = simulate(&c, 5).unwrap();
    assert_eq!(run.meta("sim.preset"), Some("gao2007"));
    assert_eq!(run.meta("sim.seed"), Some("5"));
    assert_eq!(run.meta("accel.timing.rate_hz"), Some("1000.0"));
    assert_eq!(run.meta("encoder.lines_per_rev"), Some("500"));
    assert_eq!(run.meta("accel.model.bias_mps2"), Some("0.005"));
    assert!(
        run.meta("trajectory.segment.1")
            .unwrap()
            .starts_with("move")
    );
    let step: f64 = run.meta("encoder.step_m").unwrap().parse().unwrap();
    assert!((step - STEP_M).abs() < 1e-18);
}

#[test]
fn bad_configuration_is_a_clear_error() {
    let base = SimConfig::preset("gao2007").unwrap();
    let check = |c: SimConfig, what: &str| {
        let e = simulate(&c, 0).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains(what), "{msg} should name {what}");
        e
    };
    let mut c = base.clone();
    c.accel.timing.rate_hz = -1000.0;
    check(c, "accel.timing.rate_hz");
    let mut c = base.clone();
    c.encoder.timing.rate_hz = f64::NAN;
    check(c, "encoder.timing.rate_hz");
    let mut c = base.clone();
    if let Segment::Move(m) = &mut c.trajectory.segments[1] {
        m.a_max_mps2 = 0.0;
    }
    check(c, "move.a_max_mps2");
    let mut c = base.clone();
    if let Segment::Move(m) = &mut c.trajectory.segments[1] {
        m.length_m = 0.5;
    }
    assert!(matches!(check(c, "travel"), SimError::OutOfTravel { .. }));
    let mut c = base.clone();
    c.accel.model.bias_mps2 = f64::NAN;
    assert!(matches!(check(c, "bias_mps2"), SimError::Core(_)));
    let mut c = base.clone();
    c.structure.compliance.natural_freq_hz = f64::NAN;
    check(c, "structure.compliance.natural_freq_hz");
    let mut c = base.clone();
    c.accel.anti_alias_cutoff_hz = Some(600.0);
    check(c, "Nyquist");
    let mut c = base.clone();
    c.laser.timing.dropout_probability = 1.0;
    check(c, "laser.timing.dropout_probability");
    let mut c = base.clone();
    c.encoder.latency_s = -1e-3;
    check(c, "encoder.latency_s");
    let mut c = base.clone();
    c.accel.timing.rate_hz = 1e12;
    c.accel.anti_alias_cutoff_hz = None;
    assert!(matches!(check(c, "accel"), SimError::TooManySamples { .. }));
    let mut c = base;
    c.accel.daq_bits = 0;
    assert!(matches!(check(c, "bits"), SimError::Core(_)));
    assert!(matches!(
        SimConfig::preset("gao2008"),
        Err(SimError::UnknownPreset(_))
    ));
}

#[test]
fn with_duration_repeats_the_motion_cycle_and_rests_for_the_remainder() {
    let base = SimConfig::preset("gao2007").unwrap();
    let plan = base.trajectory.plan().unwrap();
    let cycle_s = plan.duration_s();
    let want_s = 2.5 * cycle_s + base.settle_time_s;
    let long = base.with_duration_s(want_s).unwrap();
    assert_eq!(
        long.trajectory.segments.len(),
        2 * base.trajectory.segments.len()
    );
    let long_plan = long.trajectory.plan().unwrap();
    assert!((long.duration_s(&long_plan) - want_s).abs() < 1e-9);
    // gao2007 moves out once: the second cycle is its mirror image and brings it home,
    // within the same range.
    assert!(plan.final_position_m() > 0.1);
    assert!(long_plan.final_position_m().abs() < 1e-12);
    assert_eq!(long_plan.position_range_m(), plan.position_range_m());
    let first = long_plan.state_at(0.37 * cycle_s).position_m;
    assert!((first - plan.state_at(0.37 * cycle_s).position_m).abs() < 1e-12);
    let run = simulate(&long, 3).unwrap();
    let last_s = ns_to_s(*run.accel.t_ns.last().unwrap());
    assert!((last_s - want_s).abs() < 0.01, "{last_s} vs {want_s}");
    assert!(matches!(
        base.with_duration_s(0.5 * cycle_s),
        Err(SimError::DurationTooShort { .. })
    ));
    assert!(matches!(
        base.with_duration_s(f64::NAN),
        Err(SimError::InvalidParameter { .. })
    ));
}
