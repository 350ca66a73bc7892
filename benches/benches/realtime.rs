//! Real-time figure: 6 struts at 10 kHz, an encoder fix every sample, 10 s of simulated time,
//! through (a) 6 core `fusion::StrutFusion<f64>` filters and (b) one `bank::FilterBank<f64, 3>`
//! of 6 filters (`step_with_control`: the measured acceleration as control input, the same model
//! as `StrutFusion`).
//!
//! Every step (all 6 struts) is timed with `std::time::Instant` into a preallocated buffer; the
//! bench prints the fraction of one core used (total step time / simulated time), the median,
//! p99.9 and largest step time, the p99.9/median ratio, and the heap allocations counted by a
//! counting global allocator while the steps ran. Twice: played at 10 kHz (each step starts on
//! a 100 µs tick, as in a controller: 10 s of wall time a repetition) and back to back.
//!
//! Then (issue 17) a hexapod: `hexapod::fusion::HexapodFusion<f64>` (six leg filters in
//! lockstep, forward kinematics, twist and pose covariance every sample) on the twin's
//! `hexapod-gough` preset (`strut_sim::hexapod`) with its accelerometers and encoders at
//! 10 kHz, the dwell and the first tilted circle of its path (≈ 6.5 s), simulated before the
//! timing; each accelerometer instant
//! (with the encoder fixes up to it) is one timed step, back to back. The same figures: ns a
//! 6-leg step, the share of one core at 10 kHz, allocations.
//!
//! Nothing is asserted. Run: `cargo bench -p strut-benches --bench realtime` (`-- hexapod` or
//! `-- struts` for one part).
#![allow(missing_docs, unsafe_code)] // unsafe: the counting allocator only

use std::alloc::{GlobalAlloc, Layout, System};
use std::hint::black_box;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use nalgebra::{Matrix3, SVector, Vector3};
use strut_benches::{Q0_M2PS4, R_M2, lcg_uniform};
use strut_kf::filter::bank::FilterBank;
use strut_kf::filter::models;
use strut_kf::hexapod::fusion::{HexapodFusion, LegSetup};
use strut_kf::strut::fusion::{FusionConfig, StrutFusion};

struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

const STRUTS: usize = 6;
const RATE_HZ: f64 = 10_000.0;
const SECONDS: f64 = 10.0;
const DT_NS: u64 = 100_000;

/// Per-step inputs of all struts: measured acceleration (m/s²) and encoder position (m).
struct Inputs {
    accel: Vec<[f64; STRUTS]>,
    enc: Vec<[f64; STRUTS]>,
}

fn inputs(steps: usize) -> Inputs {
    let step_m = 5e-3 / 1500.0;
    let mut rng = 0x5eed_u64;
    let mut accel = Vec::with_capacity(steps);
    let mut enc = Vec::with_capacity(steps);
    for k in 0..steps {
        let t = k as f64 / RATE_HZ;
        let mut a = [0.0; STRUTS];
        let mut e = [0.0; STRUTS];
        for s in 0..STRUTS {
            let w = 2.0 * core::f64::consts::PI * (0.5 + 0.1 * s as f64);
            let p = 0.15 * (1.0 - (w * t).cos());
            a[s] = 0.15 * w * w * (w * t).cos() + 0.02 + 0.3 * lcg_uniform(&mut rng);
            e[s] = (p / step_m).round() * step_m;
        }
        accel.push(a);
        enc.push(e);
    }
    Inputs { accel, enc }
}

struct Stats {
    name: &'static str,
    steps: usize,
    total_s: f64,
    median_ns: f64,
    p999_ns: f64,
    max_ns: f64,
    allocs: usize,
}

fn stats(name: &'static str, ns: &mut [u64], allocs: usize) -> Stats {
    let total: u64 = ns.iter().sum();
    ns.sort_unstable();
    let at = |q: f64| ns[((ns.len() - 1) as f64 * q).round() as usize] as f64;
    Stats {
        name,
        steps: ns.len(),
        total_s: total as f64 * 1e-9,
        median_ns: at(0.5),
        p999_ns: at(0.999),
        max_ns: *ns.last().unwrap_or(&0) as f64,
        allocs,
    }
}

fn print(s: &Stats, timer_ns: f64) {
    println!(
        "{:<28} steps {:>7}  core used {:>6.3} %  median {:>7.1} ns  p99.9 {:>7.1} ns  max {:>9.1} ns  p99.9/median {:>5.2}  allocations {}  (timer overhead ~{timer_ns:.0} ns/step included)",
        s.name,
        s.steps,
        100.0 * s.total_s / SECONDS,
        s.median_ns,
        s.p999_ns,
        s.max_ns,
        s.p999_ns / s.median_ns,
        s.allocs
    );
}

/// The controller's clock: with `paced`, [`Pacer::wait`] spins until the next 100 µs tick, so
/// the steps are played at 10 kHz as a controller runs them (a host interrupt then lands in a
/// step only as often as the steps fill the time, ~0.4 %); without it the steps run back to back
/// (a stress test: every host interrupt of the run hits some step).
struct Pacer {
    next: Option<Instant>,
}

impl Pacer {
    fn new(paced: bool) -> Self {
        Self {
            next: paced.then(Instant::now),
        }
    }

    fn wait(&mut self) {
        let Some(next) = self.next.as_mut() else {
            return;
        };
        let period = std::time::Duration::from_nanos(DT_NS);
        *next += period;
        let mut now = Instant::now();
        while now < *next {
            std::hint::spin_loop();
            now = Instant::now();
        }
        // Fell behind (descheduled): restart the clock instead of bursting to catch up.
        if now - *next > period {
            *next = now;
        }
    }
}

/// (a) six core fusion filters.
fn run_fusion(inp: &Inputs, ns: &mut Vec<u64>, paced: bool) -> (usize, [f64; STRUTS]) {
    let mut fs: Vec<StrutFusion<f64>> = (0..STRUTS)
        .map(|_| StrutFusion::new(FusionConfig::paper()).unwrap())
        .collect();
    for (s, f) in fs.iter_mut().enumerate() {
        f.step_accel(0, inp.accel[0][s]).unwrap();
        f.fix_encoder(0, inp.enc[0][s]).unwrap();
    }
    ns.clear();
    let mut clock = Pacer::new(paced);
    let before = ALLOCS.load(Ordering::Relaxed);
    for k in 1..inp.accel.len() {
        let t_ns = k as u64 * DT_NS;
        clock.wait();
        // The samples arrive as a controller gets them, already in cache (read untimed: the
        // replay buffer is 9.6 MB and each new 4 KB page of it is a DRAM miss the prefetcher
        // does not cover, ~100 ns in 2 % of the steps).
        let (acc, enc) = (black_box(inp.accel[k]), black_box(inp.enc[k]));
        let t0 = Instant::now();
        for (s, f) in fs.iter_mut().enumerate() {
            let _ = black_box(f.step_accel(t_ns, acc[s]));
            let _ = black_box(f.fix_encoder(t_ns, enc[s]));
        }
        ns.push(t0.elapsed().as_nanos() as u64);
    }
    let allocs = ALLOCS.load(Ordering::Relaxed) - before;
    (allocs, core::array::from_fn(|s| fs[s].state()[0]))
}

/// (b) one bank of six filters, the same model (trapezoidal acceleration input).
#[allow(non_snake_case)]
fn run_bank(inp: &Inputs, ns: &mut Vec<u64>, paced: bool) -> (usize, [f64; STRUTS]) {
    let dt = 1.0 / RATE_HZ;
    let F = models::paper_f(dt).unwrap();
    let Q = models::paper_q(dt, Q0_M2PS4).unwrap();
    let b = Vector3::new(0.5 * dt * dt, dt, 0.0);
    let cfg = FusionConfig::<f64>::paper();
    let p0 = Matrix3::from_diagonal(&Vector3::from(cfg.p0_diag));
    let x0: Vec<SVector<f64, 3>> = (0..STRUTS)
        .map(|s| Vector3::new(inp.enc[0][s], 0.0, 0.0))
        .collect();
    let mut bank = FilterBank::<f64, 3>::new(STRUTS, &x0, &[p0]).unwrap();
    let mut prev = inp.accel[0];
    let mut us = [0.0; STRUTS];
    ns.clear();
    let mut clock = Pacer::new(paced);
    let before = ALLOCS.load(Ordering::Relaxed);
    for k in 1..inp.accel.len() {
        clock.wait();
        let (a, enc) = (black_box(inp.accel[k]), black_box(inp.enc[k])); // as in run_fusion
        let t0 = Instant::now();
        for s in 0..STRUTS {
            us[s] = 0.5 * (prev[s] + a[s]);
        }
        prev = a;
        let _ = black_box(bank.step_with_control(&F, &Q, &b, &us, 0, &enc, &[R_M2]));
        ns.push(t0.elapsed().as_nanos() as u64);
    }
    let allocs = ALLOCS.load(Ordering::Relaxed) - before;
    (
        allocs,
        core::array::from_fn(|s| bank.x(s).map_or(f64::NAN, |x| x[0])),
    )
}

/// One accelerometer instant of the hexapod run: the encoder fixes up to it
/// (`(leg, t_ns, extension m, valid)`, the range `enc` of [`HexSteps::fixes`]), then the six
/// specific forces.
struct HexStep {
    t_ns: u64,
    force: [f64; STRUTS],
    valid: [bool; STRUTS],
    enc: core::ops::Range<usize>,
}

struct HexSteps {
    steps: Vec<HexStep>,
    fixes: Vec<(usize, u64, f64, bool)>,
    fusion: HexapodFusion<f64>,
}

/// The `hexapod-gough` twin at 10 kHz (accelerometers and encoders), merged into time order as
/// `hexapod::run::fuse_run` does; everything before the timing.
fn hexapod_steps() -> HexSteps {
    use strut_kf::hexapod::run::{Event, events};
    use strut_sim::hexapod::{preset, simulate_hexapod};
    let mut cfg = preset("hexapod-gough").expect("preset");
    cfg.accel.timing.rate_hz = RATE_HZ;
    cfg.accel.anti_alias_cutoff_hz = Some(2000.0);
    cfg.encoder.timing.rate_hz = RATE_HZ;
    cfg.path.truncate(2); // the dwell and the first tilted circle (≈ 6 s)
    let run = simulate_hexapod(&cfg, 7).expect("simulated run");
    let setups: [LegSetup<f64>; STRUTS] = core::array::from_fn(|i| LegSetup {
        config: FusionConfig::paper(),
        encoder_latency_ns: (cfg.encoder.latency_s * 1e9) as u64,
        home_length_m: run.geometry.home_length_m[i],
        sensor_offset_m: run.geometry.sensor_offset_m[i],
    });
    let fusion = HexapodFusion::new(
        run.geometry.kinematics().expect("kinematics"),
        &setups,
        run.geometry.home_pose().expect("home pose"),
    )
    .expect("fusion");
    let (mut steps, mut fixes) = (Vec::new(), Vec::new());
    let mut start = 0;
    for ev in events(&run) {
        match ev {
            Event::Encoder(i, j) => {
                let e = &run.legs[i].encoder;
                fixes.push((i, e.t_ns[j], e.position_m[j], e.valid[j]));
            }
            Event::Accel(k) => {
                steps.push(HexStep {
                    t_ns: run.legs[0].accel.t_ns[k],
                    force: core::array::from_fn(|i| run.legs[i].accel.accel_mps2[k]),
                    valid: core::array::from_fn(|i| run.legs[i].accel.valid[k]),
                    enc: start..fixes.len(),
                });
                start = fixes.len();
            }
        }
    }
    HexSteps {
        steps,
        fixes,
        fusion,
    }
}

/// (c) the hexapod: one timed step per accelerometer instant. Returns the allocations, the
/// poses emitted and the forward-kinematics failures flagged.
fn run_hexapod(h: &HexSteps, ns: &mut Vec<u64>) -> (usize, usize, usize) {
    let mut f = h.fusion.clone();
    ns.clear();
    let (mut poses, mut failed) = (0, 0);
    let before = ALLOCS.load(Ordering::Relaxed);
    for st in &h.steps {
        let t0 = Instant::now();
        for &(leg, t, pos, ok) in &h.fixes[st.enc.clone()] {
            if let Some(p) = f.encoder_leg(leg, t, pos, ok) {
                poses += 1;
                failed +=
                    usize::from(p.flags & strut_kf::hexapod::fusion::pose_flags::FK_FAILED != 0);
                black_box(&p);
            }
        }
        if let Some(p) = f.accel(st.t_ns, &st.force, &st.valid) {
            poses += 1;
            failed += usize::from(p.flags & strut_kf::hexapod::fusion::pose_flags::FK_FAILED != 0);
            black_box(&p);
        }
        ns.push(t0.elapsed().as_nanos() as u64);
    }
    (ALLOCS.load(Ordering::Relaxed) - before, poses, failed)
}

fn hexapod_main() {
    let h = hexapod_steps();
    let simulated_s = h.steps.len() as f64 / RATE_HZ;
    println!(
        "hexapod: HexapodFusion<f64>, hexapod-gough twin, accelerometers and encoders at {RATE_HZ} Hz, {simulated_s:.2} s ({} steps, {} encoder fixes), back to back; 5 repetitions",
        h.steps.len(),
        h.fixes.len()
    );
    let mut ns = vec![0; h.steps.len()];
    for rep in 0..5 {
        let (allocs, poses, failed) = run_hexapod(&h, &mut ns);
        let total: u64 = ns.iter().sum();
        let s = stats("HexapodFusion<f64> (6 legs)", &mut ns, allocs);
        println!(
            "-- repetition {}: core used at 10 kHz {:>6.3} %  mean {:>8.1} ns  median {:>8.1} ns  p99.9 {:>8.1} ns  max {:>10.1} ns  allocations {}  poses {}  FK failed {}",
            rep + 1,
            100.0 * total as f64 * 1e-9 / simulated_s,
            total as f64 / s.steps as f64,
            s.median_ns,
            s.p999_ns,
            s.max_ns,
            s.allocs,
            poses,
            failed
        );
    }
}

fn main() {
    // criterion-style arguments (`--bench`) are ignored; `hexapod` or `struts` picks one part.
    let args: Vec<String> = std::env::args().collect();
    let only = |part: &str| args.iter().any(|a| a == part);
    let (struts, hexapod) = match (only("struts"), only("hexapod")) {
        (false, false) => (true, true),
        picked => picked,
    };
    if struts {
        struts_main();
    }
    if hexapod {
        hexapod_main();
    }
}

fn struts_main() {
    let steps = (RATE_HZ * SECONDS) as usize + 1;
    let inp = inputs(steps);
    let mut ns = Vec::with_capacity(steps);
    // Cost of the timing itself.
    let mut timer = Vec::with_capacity(steps);
    for _ in 0..steps {
        let t0 = Instant::now();
        timer.push(t0.elapsed().as_nanos() as u64);
    }
    timer.sort_unstable();
    let timer_ns = timer[timer.len() / 2] as f64;
    let timer_p999 = timer[((timer.len() - 1) as f64 * 0.999).round() as usize];
    println!(
        "real time: {STRUTS} struts x {RATE_HZ} Hz, encoder fix every sample, {SECONDS} s simulated; 3 repetitions each"
    );
    println!(
        "timer alone (Instant::now twice, nothing between): median {timer_ns:.0} ns, p99.9 {timer_p999} ns"
    );
    // Touch the timing buffer once, so that no page fault lands in a timed step.
    ns.resize(steps, 0);
    for (paced, label) in [(true, "played at 10 kHz (paced)"), (false, "back to back")] {
        println!("== {label}");
        for rep in 0..3 {
            let (allocs, pa) = run_fusion(&inp, &mut ns, paced);
            let sa = stats("6 x StrutFusion<f64>", &mut ns, allocs);
            let (allocs, pb) = run_bank(&inp, &mut ns, paced);
            let sb = stats("FilterBank<f64, 3> (K = 6)", &mut ns, allocs);
            println!("-- repetition {}", rep + 1);
            print(&sa, timer_ns);
            print(&sb, timer_ns);
            let worst = pa
                .iter()
                .zip(&pb)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0_f64, f64::max);
            println!("   final positions: largest |fusion - bank| = {worst:.2e} m");
        }
    }
}
