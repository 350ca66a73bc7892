//! Fault injection on twin runs (`gao2007`, `inclined_compliant`): what the fused estimate
//! flags and how fast it returns to its normal error, for the offline driver (`fuse_run`) and
//! the streaming one (`RunDriver`).
//!
//! "Normal error" is the clean run's RMS position error against the laser (after the first
//! 0.5 s); "recovered" is the first time after the fault's end from which the error stays
//! within 3× that for [`HOLD_S`] (or to the end of the run). The figures are printed
//! (`cargo test --release -p strut-eval --test faults -- --nocapture`) and recorded in
//! `docs/reliability.md`. Faults the filter cannot see are asserted as what they are (a
//! figure), not as a pass.

use strut_eval::{Trace, accuracy, precorrect};
use strut_kf::strut::driver::{Output, RunDriver};
use strut_kf::strut::fusion::{Estimate, FusionConfig, ProcessNoise, flags};
use strut_kf::strut::offline::{FuseOptions, FusedRun, fuse_run};
use strut_kf::strut::run::Run;
use strut_sim::{SimConfig, simulate};

const MS: u64 = 1_000_000;
/// How long the error must stay in the band to count as recovered, s.
const HOLD_S: f64 = 0.3;
/// Band of "normal" error: this many times the clean run's RMS.
const BAND: f64 = 3.0;
/// χ² gate of the gated configurations (1 dof, ≈ 5σ).
const GATE: f64 = 25.0;

struct Case {
    name: &'static str,
    run: Run,
    cfg: FusionConfig<f64>,
    /// Fault window start, ns (during a move).
    t_fault: u64,
    /// Clean run's RMS position error, m.
    clean_rms: f64,
    clean: FusedRun,
}

/// Encoder step of the paper's encoder (both presets), m.
fn step_m(sim: &SimConfig) -> f64 {
    strut_kf::sensor::quantisers::Encoder::<f64>::new(
        sim.encoder.lines_per_rev,
        sim.encoder.quadrature_x4,
        sim.encoder.belt_ratio,
        sim.encoder.screw_pitch_m,
    )
    .unwrap()
    .step_m()
}

fn config(sim: &SimConfig, gate: Option<f64>) -> FusionConfig<f64> {
    let mut c = FusionConfig::paper();
    c.process_noise = ProcessNoise::Physical {
        accel_white_psd_m2ps3: 9e-5,
        bias_rw_psd_m2ps5: 3e-9,
    };
    let s = step_m(sim);
    c.r_encoder_m2 = s * s / 12.0;
    let wn = core::f64::consts::TAU * sim.structure.compliance.natural_freq_hz;
    c.compliance_s2 = 1.0 / (wn * wn);
    c.compliance_tau_s = 0.005;
    c.gate_chi2 = gate;
    c
}

fn fuse(run: &Run, cfg: &FusionConfig<f64>) -> FusedRun {
    fuse_run(run, cfg, &FuseOptions::default()).expect("fuse_run")
}

/// Per-estimate position error against the laser (linear interpolation; NaN outside it).
fn errors(run: &Run, es: &[Estimate<f64>]) -> Vec<(u64, f64)> {
    let r = run.reference.as_ref().expect("laser");
    let mut j = 0usize;
    es.iter()
        .map(|e| {
            while j + 1 < r.t_ns.len() && r.t_ns[j + 1] <= e.t_ns {
                j += 1;
            }
            let err = if j + 1 < r.t_ns.len() && r.t_ns[j] <= e.t_ns && r.valid[j] && r.valid[j + 1]
            {
                let (t0, t1) = (r.t_ns[j] as f64, r.t_ns[j + 1] as f64);
                let w = (e.t_ns as f64 - t0) / (t1 - t0);
                let p = r.position_m[j] * (1.0 - w) + r.position_m[j + 1] * w;
                e.position_m - p
            } else {
                f64::NAN
            };
            (e.t_ns, err)
        })
        .collect()
}

fn rms_after(errs: &[(u64, f64)], from_ns: u64) -> f64 {
    let v: Vec<f64> = errs
        .iter()
        .filter(|(t, e)| *t >= from_ns && e.is_finite())
        .map(|(_, e)| e * e)
        .collect();
    (v.iter().sum::<f64>() / v.len() as f64).sqrt()
}

fn case(preset: &'static str, seed: u64, t_fault_s: f64, gate: Option<f64>) -> Case {
    let sim = SimConfig::preset(preset).unwrap();
    // Pre-corrected (bias, and gravity on the inclined strut, from the rest segments), as the
    // project's pipeline fuses; the raw inclined run locks a gated filter out (finding F3).
    let (run, _) = precorrect(&simulate(&sim, seed).unwrap()).unwrap();
    let cfg = config(&sim, gate);
    let clean = fuse(&run, &cfg);
    let clean_rms = rms_after(&errors(&run, &clean.estimates), 500 * MS);
    Case {
        name: preset,
        run,
        cfg,
        t_fault: (t_fault_s * 1e9) as u64,
        clean_rms,
        clean,
    }
}

/// What a fault did: flags seen over the fault (and up to 100 ms after), the peak error, the
/// recovery time after the fault's end and the RMS/STD error over 0.5 s after recovery.
#[derive(Debug)]
struct Outcome {
    flags: u16,
    peak_err_m: f64,
    /// Seconds after the fault's end; None = not within the run.
    recovery_s: Option<f64>,
    after_std_m: f64,
    after_rms_m: f64,
}

fn flag_names(bits: u16) -> String {
    let v: Vec<&str> = (0..flags::NAMES.len())
        .filter(|i| bits & (1 << i) != 0)
        .map(|i| flags::NAMES[i])
        .collect();
    v.join("+")
}

fn outcome(c: &Case, run: &Run, es: &[Estimate<f64>], t_end: u64) -> Outcome {
    let errs = errors(run, es);
    let mut fl = 0u16;
    let mut peak: f64 = 0.0;
    for (e, (t, err)) in es.iter().zip(&errs) {
        if *t >= c.t_fault && *t < t_end + 100 * MS {
            fl |= e.flags;
            if err.is_finite() {
                peak = peak.max(err.abs());
            }
        }
    }
    // Deviation from the clean run's estimate at the same time: "recovered" = back within
    // BAND × the clean RMS of where the clean filter is, and staying there for HOLD_S.
    let band = BAND * c.clean_rms;
    let ce = &c.clean.estimates;
    let dev = |e: &Estimate<f64>| {
        let k = ce.partition_point(|x| x.t_ns < e.t_ns);
        ce.get(k)
            .filter(|x| x.t_ns == e.t_ns)
            .map_or(f64::NAN, |x| (e.position_m - x.position_m).abs())
    };
    let hold = (HOLD_S * 1e9) as u64;
    let t_last = es.last().map_or(0, |x| x.t_ns);
    let last_out = es
        .iter()
        .rev()
        .take_while(|e| e.t_ns >= t_end)
        .find(|e| dev(e) > band)
        .map(|e| e.t_ns);
    let recovered_at = match last_out {
        None => Some(t_end),
        Some(t) if t + hold <= t_last => Some(t),
        Some(_) => None,
    };
    let (after_std_m, after_rms_m) = recovered_at.map_or((f64::NAN, f64::NAN), |t0| {
        let w: Vec<Estimate<f64>> = es
            .iter()
            .filter(|e| e.t_ns >= t0 && e.t_ns < t0 + 500 * MS)
            .copied()
            .collect();
        accuracy(run, &Trace::from_estimates(&w))
            .map_or((f64::NAN, f64::NAN), |a| (a.position.std, a.position.rms))
    });
    Outcome {
        flags: fl,
        peak_err_m: peak,
        recovery_s: recovered_at.map(|t| (t - t_end) as f64 * 1e-9),
        after_std_m,
        after_rms_m,
    }
}

fn report(c: &Case, fault: &str, o: &Outcome) {
    println!(
        "| {} | {fault} | {} | {} | peak {:.3} mm, after {:.1} µm RMS ({:.1} µm STD) vs clean {:.1} µm RMS |",
        c.name,
        flag_names(o.flags),
        o.recovery_s
            .map_or("not in run".to_owned(), |s| format!("{:.0} ms", s * 1e3)),
        o.peak_err_m * 1e3,
        o.after_rms_m * 1e6,
        o.after_std_m * 1e6,
        c.clean_rms * 1e6,
    );
}

/// The streaming driver over the run's streams in file order (each stream by its own index;
/// ties: accelerometer first, as `fuse_run`), one output per accelerometer sample it accepts.
fn stream(run: &Run, cfg: &FusionConfig<f64>, latency_ns: u64) -> Vec<Output<f64>> {
    let mut d = RunDriver::new(*cfg).unwrap().with_latency_ns(latency_ns);
    let (a, e) = (&run.accel, &run.encoder);
    let (mut i, mut j) = (0, 0);
    let mut out = Vec::with_capacity(a.len());
    while i < a.len() || j < e.len() {
        let take_accel =
            j >= e.len() || (i < a.len() && a.t_ns[i] <= e.t_ns[j].saturating_sub(latency_ns));
        let o = if take_accel {
            i += 1;
            d.accel(a.t_ns[i - 1], a.accel_mps2[i - 1], a.valid[i - 1], &mut ())
        } else {
            j += 1;
            d.encoder(e.t_ns[j - 1], e.position_m[j - 1], e.valid[j - 1], &mut ())
        };
        out.extend(o);
    }
    out.extend(d.finish());
    out
}

/// Runs a faulty run through both drivers; checks they agree (same estimates where the
/// streams are in time order) and everything is finite.
fn both(c: &Case, run: &Run, cfg: &FusionConfig<f64>) -> Vec<Estimate<f64>> {
    let off = fuse(run, cfg);
    let st = stream(run, cfg, 0);
    assert_eq!(
        st.len(),
        off.estimates.len(),
        "{}: one output a sample",
        c.name
    );
    for (a, b) in st.iter().zip(&off.estimates) {
        assert_eq!(a.estimate, *b, "{}: streaming and offline differ", c.name);
    }
    assert!(
        off.estimates
            .iter()
            .all(|e| e.position_m.is_finite() && e.sigma_position_m.is_finite()),
        "{}: non-finite estimate",
        c.name
    );
    off.estimates
}

/// The two twin cases. The gate is applied on `gao2007` only: on `inclined_compliant` this
/// (untuned) configuration with a χ² = 25 gate locks out even pre-corrected (finding F3), so
/// that case runs ungated, as the paper's filter.
fn cases(gate: Option<f64>) -> [Case; 2] {
    [
        case("gao2007", 3, 1.5, gate),
        case("inclined_compliant", 3, 1.0, None),
    ]
}

fn span(t: &[u64], from: u64, to: u64) -> impl Iterator<Item = usize> + '_ {
    t.iter()
        .enumerate()
        .filter(move |(_, x)| **x >= from && **x < to)
        .map(|(i, _)| i)
}

#[test]
fn clean_runs_are_the_baseline() {
    for c in cases(Some(GATE)) {
        println!(
            "{}: clean RMS {:.1} µm, gated {} of {} fixes, mean NIS {:.2}",
            c.name,
            c.clean_rms * 1e6,
            c.clean.counters.gated,
            c.clean.counters.fixes + c.clean.counters.gated,
            c.clean.mean_nis
        );
        assert!(c.clean_rms < 500e-6, "{}: {}", c.name, c.clean_rms);
        // The gate hardly fires on a clean run (< 1 % of the fixes).
        assert!(
            c.clean.counters.gated * 100 < c.clean.counters.fixes,
            "{}",
            c.name
        );
        let _ = both(&c, &c.run, &c.cfg);
    }
}

#[test]
fn encoder_dropouts_are_flagged_and_recovered() {
    for c in cases(Some(GATE)) {
        for len_ms in [10u64, 50, 100, 200, 500, 1000, 2000] {
            let mut run = c.run.clone();
            let t_end = c.t_fault + len_ms * MS;
            for i in span(&run.encoder.t_ns.clone(), c.t_fault, t_end) {
                run.encoder.valid[i] = false;
            }
            let es = both(&c, &run, &c.cfg);
            let o = outcome(&c, &run, &es, t_end);
            report(&c, &format!("encoder dropout {len_ms} ms"), &o);
            assert!(o.flags & flags::ENCODER_INVALID != 0, "{o:?}");
            if len_ms > 60 {
                assert!(o.flags & flags::DROPOUT != 0, "{len_ms} ms: {o:?}");
            }
            // σ grows over the dropout and the error stays within a few of its σ.
            let inside: Vec<&Estimate<f64>> = es
                .iter()
                .filter(|e| e.t_ns >= c.t_fault && e.t_ns < t_end)
                .collect();
            let (s0, s1) = (
                inside[0].sigma_position_m,
                inside.last().unwrap().sigma_position_m,
            );
            assert!(len_ms < 50 || s1 > 2.0 * s0, "{len_ms} ms: σ {s0} -> {s1}");
            let rec = o.recovery_s.expect("recovers within the run");
            assert!(rec < 0.5, "{len_ms} ms: recovery {rec} s");
        }
    }
}

#[test]
fn stuck_encoder_without_gate_is_followed_with_gate_is_gated() {
    for gate in [None, Some(GATE)] {
        for c in cases(gate) {
            let mut run = c.run.clone();
            let t_end = c.t_fault + 200 * MS;
            let idx: Vec<usize> = span(&run.encoder.t_ns, c.t_fault, t_end).collect();
            let held = run.encoder.position_m[idx[0]];
            for &i in &idx {
                run.encoder.position_m[i] = held;
            }
            let es = both(&c, &run, &c.cfg);
            let o = outcome(&c, &run, &es, t_end);
            report(&c, &format!("stuck encoder 200 ms, gate {gate:?}"), &o);
            let moved = (c.run.encoder.position_m[*idx.last().unwrap()] - held).abs();
            if c.cfg.gate_chi2.is_none() {
                // Undetectable without a gate: the estimate follows the stuck value.
                assert_eq!(o.flags & (flags::GATED | flags::ENCODER_INVALID), 0);
                assert!(
                    o.peak_err_m > 0.3 * moved,
                    "peak {} moved {moved}",
                    o.peak_err_m
                );
            } else {
                assert!(o.flags & flags::GATED != 0, "{o:?}");
                assert!(
                    o.peak_err_m < 0.3 * moved,
                    "peak {} moved {moved}",
                    o.peak_err_m
                );
            }
            assert!(o.recovery_s.is_some(), "{o:?}");
        }
    }
}

#[test]
fn encoder_count_jump_is_a_permanent_offset() {
    for c in cases(Some(GATE)) {
        let step = step_m(&SimConfig::preset(c.name).unwrap());
        for n in [1i64, 10, 100, 1000] {
            let mut run = c.run.clone();
            for i in span(&run.encoder.t_ns.clone(), c.t_fault, u64::MAX) {
                run.encoder.position_m[i] += n as f64 * step;
            }
            let es = both(&c, &run, &c.cfg);
            let o = outcome(&c, &run, &es, c.t_fault);
            report(&c, &format!("encoder jump {n} counts"), &o);
            // The encoder is the filter's only absolute reference: after the jump the estimate
            // follows it, offset by n counts (against the laser).
            let errs = errors(&run, &es);
            let tail = rms_after(&errs, c.t_fault + 1000 * MS);
            let off = n as f64 * step;
            assert!(
                (tail - off).abs() < 0.2 * off + 3.0 * c.clean_rms,
                "{n}: tail RMS {tail} vs offset {off}"
            );
            if n >= 100 && c.cfg.gate_chi2.is_some() {
                assert!(o.flags & flags::GATED != 0, "{n} counts: {o:?}");
            }
        }
    }
}

#[test]
fn single_encoder_glitch_is_gated() {
    for c in cases(Some(GATE)) {
        let step = step_m(&SimConfig::preset(c.name).unwrap());
        let mut run = c.run.clone();
        let i = span(&run.encoder.t_ns, c.t_fault, u64::MAX).next().unwrap();
        run.encoder.position_m[i] += 100.0 * step;
        let es = both(&c, &run, &c.cfg);
        let o = outcome(&c, &run, &es, run.encoder.t_ns[i] + 1);
        report(&c, "one-sample glitch of 100 counts", &o);
        if c.cfg.gate_chi2.is_some() {
            assert!(o.flags & flags::GATED != 0, "{o:?}");
            assert!(o.peak_err_m < BAND * c.clean_rms + 10e-6, "{o:?}");
        }
        assert!(o.recovery_s.is_some(), "{o:?}");
    }
}

#[test]
fn accelerometer_saturation_marked_and_unmarked() {
    for mut c in cases(Some(GATE)) {
        let amax = c
            .run
            .accel
            .accel_mps2
            .iter()
            .fold(0.0f64, |m, a| m.max(a.abs()));
        // A DAQ range of 60 % of the run's peak: the peaks of every move saturate.
        let lim = 0.6 * amax;
        for marked in [true, false] {
            let mut run = c.run.clone();
            let mut first = None;
            let mut last = 0;
            for i in 0..run.accel.len() {
                let a = run.accel.accel_mps2[i];
                if a.abs() > lim {
                    run.accel.accel_mps2[i] = lim.copysign(a);
                    if marked {
                        run.accel.valid[i] = false;
                    }
                    first.get_or_insert(run.accel.t_ns[i]);
                    last = run.accel.t_ns[i];
                }
            }
            c.t_fault = first.expect("the peaks saturate");
            let es = both(&c, &run, &c.cfg);
            let o = outcome(&c, &run, &es, last);
            report(
                &c,
                &format!("accel saturation at 60 % of peak, marked invalid: {marked}"),
                &o,
            );
            // Marked: flagged. Unmarked: invisible to the filter (the inclined run's own
            // DAQ saturation still flags its samples).
            assert!(!marked || o.flags & flags::ACCEL_INVALID != 0, "{o:?}");
            if c.name == "gao2007" {
                assert_eq!(o.flags & flags::ACCEL_INVALID != 0, marked, "{o:?}");
            }
            assert!(o.recovery_s.is_some(), "{o:?}");
        }
    }
}

#[test]
fn nan_accel_bursts_are_skipped() {
    for c in cases(Some(GATE)) {
        for burst in [1usize, 10, 100, 1000] {
            let mut run = c.run.clone();
            let i0 = span(&run.accel.t_ns, c.t_fault, u64::MAX).next().unwrap();
            let i1 = (i0 + burst).min(run.accel.len());
            // NaN while still marked valid: a recorder bug the filter must survive.
            for i in i0..i1 {
                run.accel.accel_mps2[i] = f64::NAN;
            }
            let t_end = run.accel.t_ns[i1 - 1];
            let es = both(&c, &run, &c.cfg);
            let o = outcome(&c, &run, &es, t_end);
            report(&c, &format!("NaN accel burst of {burst} samples"), &o);
            assert!(o.flags & flags::ACCEL_INVALID != 0, "{o:?}");
            assert!(
                es[i0..i1]
                    .iter()
                    .all(|e| e.flags & flags::ACCEL_INVALID != 0)
            );
            assert!(o.recovery_s.is_some_and(|s| s < 0.5), "{o:?}");
        }
    }
}

#[test]
fn timestamp_jitter_costs_little() {
    for preset in ["gao2007", "inclined_compliant"] {
        let mut sim = SimConfig::preset(preset).unwrap();
        let c = case(preset, 3, 1.0, (preset == "gao2007").then_some(GATE));
        let rate = sim.accel.timing.rate_hz;
        // 10 % of the accelerometer period on both streams, not corrected.
        sim.accel.timing.jitter_s = 0.1 / rate;
        sim.encoder.timing.jitter_s = 0.1 / sim.encoder.timing.rate_hz;
        let (run, _) = precorrect(&simulate(&sim, 3).unwrap()).unwrap();
        let es = both(&c, &run, &c.cfg);
        let rms = rms_after(&errors(&run, &es), 500 * MS);
        println!(
            "| {preset} | jitter 10 % of the period, both streams | none | - | RMS {:.1} µm vs clean {:.1} µm |",
            rms * 1e6,
            c.clean_rms * 1e6
        );
        assert!(rms < 2.0 * c.clean_rms, "{rms} vs {}", c.clean_rms);
    }
}

#[test]
fn reversed_timestamps_offline_refuses_streaming_flags_and_continues() {
    for c in cases(Some(GATE)) {
        for on_encoder in [false, true] {
            let mut run = c.run.clone();
            let t = if on_encoder {
                &mut run.encoder.t_ns
            } else {
                &mut run.accel.t_ns
            };
            let i = t.iter().position(|&x| x >= c.t_fault).unwrap();
            t.swap(i, i + 1);
            // Offline: the whole run is refused (finding, see docs/reliability.md).
            assert!(matches!(
                fuse_run(&run, &c.cfg, &FuseOptions::default()),
                Err(strut_kf::Error::NonMonotonicTime { .. })
            ));
            // Streaming: the backwards event is dropped and flagged, the rest fused.
            let out = stream(&run, &c.cfg, 0);
            let es: Vec<Estimate<f64>> = out.iter().map(|o| o.estimate).collect();
            let n_expected = run.accel.len() - usize::from(!on_encoder);
            assert_eq!(es.len(), n_expected);
            assert!(es.iter().any(|e| e.flags & flags::OUT_OF_ORDER != 0));
            let o = outcome(&c, &run, &es, c.t_fault + MS);
            report(
                &c,
                &format!(
                    "swapped neighbouring {} stamps (RunDriver)",
                    if on_encoder { "encoder" } else { "accel" }
                ),
                &o,
            );
            assert!(o.recovery_s.is_some_and(|s| s < 0.1), "{o:?}");
        }
    }
}

#[test]
fn clock_offset_between_streams() {
    for c in cases(Some(GATE)) {
        for shift_ms in [5i64, -5] {
            let mut run = c.run.clone();
            for t in &mut run.encoder.t_ns {
                *t = t.saturating_add_signed(shift_ms * MS as i64);
            }
            let es = both(&c, &run, &c.cfg);
            let rms = rms_after(&errors(&run, &es), 500 * MS);
            let off = fuse(&run, &c.cfg);
            println!(
                "| {} | encoder stamps {shift_ms:+} ms | gated {} | - | RMS {:.1} µm vs clean {:.1} µm, mean NIS {:.1} vs {:.2} |",
                c.name,
                off.counters.gated,
                rms * 1e6,
                c.clean_rms * 1e6,
                off.mean_nis,
                c.clean.mean_nis
            );
            // Undetected (finding F4): no flag, and with the compliance term's inflated R the
            // mean NIS hardly moves, while the error grows by v·5 ms during the moves.
            assert_eq!(off.counters.gated, 0);
            assert!(
                off.mean_nis < 3.0 * c.clean.mean_nis,
                "{shift_ms}: NIS {}",
                off.mean_nis
            );
            assert!(rms > 2.0 * c.clean_rms, "{shift_ms}: {rms}");
            if shift_ms > 0 {
                // A late-stamped encoder is a latency: declaring it restores the clean error.
                let fixed = fuse_run(
                    &run,
                    &c.cfg,
                    &FuseOptions {
                        encoder_latency_s: shift_ms as f64 * 1e-3,
                        ..FuseOptions::default()
                    },
                )
                .unwrap();
                let rms_fixed = rms_after(&errors(&run, &fixed.estimates), 500 * MS);
                println!(
                    "| {} | encoder stamps {shift_ms:+} ms, encoder_latency_s = 5 ms | - | - | RMS {:.1} µm |",
                    c.name,
                    rms_fixed * 1e6
                );
                assert!(rms_fixed < 1.2 * c.clean_rms, "{rms_fixed}");
            }
        }
    }
}

/// Finding F3: a gated filter on the *raw* inclined run (gravity along the strut, 4.9 m/s², a
/// bias far outside the paper's P0 σ of 17 mm/s² meant for pre-corrected data) rejects its
/// first fixes, drifts, and the gate then rejects every later fix (next test). With
/// `reacquire_after` set, the filter re-acquires the encoder after that many gated fixes in a
/// row (flagged `reinitialised`), which bounds the drift to what builds up in between.
#[test]
fn reacquisition_bounds_the_gate_lock_out_on_raw_inclined_run() {
    let sim = SimConfig::preset("inclined_compliant").unwrap();
    let run = simulate(&sim, 3).unwrap();
    let locked = fuse(&run, &config(&sim, Some(GATE)));
    let mut cfg = config(&sim, Some(GATE));
    cfg.reacquire_after = 20;
    let out = fuse(&run, &cfg);
    let rms = |o: &FusedRun| rms_after(&errors(&run, &o.estimates), 500 * MS);
    let (rms_locked, rms_reacq) = (rms(&locked), rms(&out));
    println!(
        "| inclined_compliant raw | gate 25, reacquire_after 20 | gated+reinitialised | 20 fixes | RMS {:.3} mm (locked out: {:.1} m), {} re-acquisitions |",
        rms_reacq * 1e3,
        rms_locked,
        out.counters.reinitialised
    );
    assert!(out.counters.reinitialised > 0);
    assert!(
        out.estimates
            .iter()
            .any(|e| e.flags & flags::REINITIALISED != 0)
    );
    assert!(
        rms_reacq * 100.0 < rms_locked,
        "{rms_reacq} vs {rms_locked}"
    );
}

/// The same lock-out, measured: what the filter does today (so a change is noticed).
#[test]
fn gate_lock_out_on_raw_inclined_run_is_flagged() {
    let sim = SimConfig::preset("inclined_compliant").unwrap();
    let run = simulate(&sim, 3).unwrap();
    let out = fuse(&run, &config(&sim, Some(GATE)));
    let rms = rms_after(&errors(&run, &out.estimates), 500 * MS);
    println!(
        "| inclined_compliant raw (not pre-corrected) | gate 25 | gated+dropout | never | gated {} of {} fixes, RMS {:.1} m |",
        out.counters.gated,
        out.counters.fixes + out.counters.gated,
        rms
    );
    // Not silent: every late estimate says it is inertial only.
    let late = &out.estimates[out.estimates.len() / 2..];
    assert!(late.iter().all(|e| e.flags & flags::DROPOUT != 0));
    assert!(out.counters.gated > 10 * out.counters.fixes);
}
