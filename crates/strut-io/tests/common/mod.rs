//! Deterministic synthetic runs shared by the tests and the examples (no random crate: a
//! xorshift generator, so fixture files are reproducible byte for byte).
#![allow(dead_code, clippy::ref_option)]

use strut_io::EstimateSample;
use strut_kf::strut::run::{AccelStream, PositionStream, Run, Truth};

/// xorshift64*.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.max(1))
    }
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in [-1, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
    /// Any finite f64 (random bit pattern, NaN/inf rejected).
    pub fn any_finite(&mut self) -> f64 {
        loop {
            let v = f64::from_bits(self.next_u64());
            if v.is_finite() {
                return v;
            }
        }
    }
}

/// Values that stress a decimal round trip.
pub const TRICKY: [f64; 10] = [
    -0.0,
    5e-324,
    f64::MIN_POSITIVE,
    f64::MAX,
    f64::MIN,
    0.1 + 0.2,
    1.0 / 3.0,
    -2.225_073_858_507_201e-308,
    9_007_199_254_740_993.0,
    1e-7,
];

/// A simulated-looking run: accel at `accel_hz` with cross axes and temperature, encoder at a
/// tenth of that with counts, reference at a hundredth, truth at the accel rate. A few samples
/// are invalid with a finite value; sample values include [`TRICKY`] and random bit patterns.
pub fn make_run(strut: &str, n_accel: usize, accel_hz: u64, seed: u64) -> Run {
    let mut rng = Rng::new(seed);
    let period = 1_000_000_000 / accel_hz;
    let t0 = 1_700_000_000_000_000_000u64 + seed;
    let mut accel = AccelStream {
        cross_y_mps2: Some(Vec::new()),
        cross_z_mps2: Some(Vec::new()),
        temperature_c: Some(Vec::new()),
        ..AccelStream::default()
    };
    let mut truth = Truth::default();
    for i in 0..n_accel {
        let t = t0 + i as u64 * period;
        let s = i as f64 / accel_hz as f64;
        let a_true = 2.0 * (6.0 * s).sin();
        let a = match i % 97 {
            3 => TRICKY[(i / 97) % TRICKY.len()],
            5 => rng.any_finite(),
            _ => a_true + 0.3 * rng.unit(),
        };
        accel.t_ns.push(t);
        accel.accel_mps2.push(a);
        accel.cross_y_mps2.as_mut().unwrap().push(0.01 * rng.unit());
        accel
            .cross_z_mps2
            .as_mut()
            .unwrap()
            .push(-9.81 + 0.01 * rng.unit());
        accel
            .temperature_c
            .as_mut()
            .unwrap()
            .push(23.5 + 0.001 * i as f64);
        accel.valid.push(i % 211 != 17);
        truth.t_ns.push(t);
        truth.position_m.push(0.15 - 0.15 * (6.0 * s).cos() / 18.0);
        truth.velocity_mps.push(2.0 * (6.0 * s).sin() / 6.0);
        truth.accel_mps2.push(a_true);
    }
    let mut encoder = PositionStream {
        count: Some(Vec::new()),
        ..PositionStream::default()
    };
    let mut reference = PositionStream::default();
    let step = 5e-3 / 1500.0;
    for (i, &t) in truth.t_ns.iter().enumerate() {
        if i % 10 == 0 {
            let p = truth.position_m[i];
            let c = (p / step).round() as i64;
            encoder.t_ns.push(t + 250);
            encoder.position_m.push(c as f64 * step);
            encoder.count.as_mut().unwrap().push(c);
            encoder.valid.push(i % 770 != 0 || i == 0);
        }
        if i % 100 == 0 {
            reference.t_ns.push(t);
            reference
                .position_m
                .push(truth.position_m[i] + 1e-7 * rng.unit());
            reference.valid.push(true);
        }
    }
    Run {
        strut: strut.to_owned(),
        accel,
        encoder,
        reference: Some(reference),
        truth: Some(truth),
        metadata: vec![
            ("preset".into(), "paper-300mm".into()),
            ("seed".into(), seed.to_string()),
            ("sensor.accel.sigma_mps2".into(), "0.3".into()),
        ],
    }
}

/// Estimates at the encoder times, some with an innovation and flags.
pub fn make_estimates(run: &Run) -> Vec<(u64, EstimateSample)> {
    let mut rng = Rng::new(99);
    run.encoder
        .t_ns
        .iter()
        .enumerate()
        .map(|(i, &t)| {
            let fix = i % 3 != 2;
            let mut flags = Vec::new();
            if i % 7 == 1 {
                flags.push(strut_io::schema::flags::GATED.to_owned());
            }
            if !run.encoder.valid[i] {
                flags.push(strut_io::schema::flags::DROPOUT.to_owned());
            }
            (
                t,
                EstimateSample {
                    position_m: run.encoder.position_m[i] + 1e-6 * rng.unit(),
                    velocity_mps: rng.unit(),
                    accel_bias_mps2: 0.01 * rng.unit(),
                    sigma_position_m: 1e-5 * (1.0 + rng.unit().abs()),
                    sigma_velocity_mps: 1e-3,
                    innovation_m: fix.then(|| 1e-6 * rng.unit()),
                    nis: fix.then(|| rng.unit().abs() * 3.0),
                    flags,
                },
            )
        })
        .collect()
}

/// Bitwise equality of two f64 slices (so -0.0 ≠ 0.0 and NaN == NaN of the same bits).
pub fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

fn same_opt(a: &Option<Vec<f64>>, b: &Option<Vec<f64>>) -> bool {
    match (a, b) {
        (Some(a), Some(b)) => same_bits(a, b),
        (None, None) => true,
        _ => false,
    }
}

fn same_pos(a: &PositionStream, b: &PositionStream) -> bool {
    a.t_ns == b.t_ns
        && same_bits(&a.position_m, &b.position_m)
        && a.count == b.count
        && a.valid == b.valid
}

/// Bit-identical runs (metadata compared sorted by key: MCAP metadata maps are sorted).
pub fn assert_runs_bit_identical(a: &Run, b: &Run) {
    assert_eq!(a.strut, b.strut);
    assert_eq!(a.accel.t_ns, b.accel.t_ns, "accel times");
    assert!(
        same_bits(&a.accel.accel_mps2, &b.accel.accel_mps2),
        "accel values"
    );
    assert!(
        same_opt(&a.accel.cross_y_mps2, &b.accel.cross_y_mps2),
        "cross y"
    );
    assert!(
        same_opt(&a.accel.cross_z_mps2, &b.accel.cross_z_mps2),
        "cross z"
    );
    assert!(
        same_opt(&a.accel.temperature_c, &b.accel.temperature_c),
        "temperature"
    );
    assert_eq!(a.accel.valid, b.accel.valid, "accel valid");
    assert!(same_pos(&a.encoder, &b.encoder), "encoder");
    match (&a.reference, &b.reference) {
        (Some(x), Some(y)) => assert!(same_pos(x, y), "reference"),
        (None, None) => {}
        _ => panic!("reference presence differs"),
    }
    match (&a.truth, &b.truth) {
        (Some(x), Some(y)) => {
            assert_eq!(x.t_ns, y.t_ns);
            assert!(same_bits(&x.position_m, &y.position_m));
            assert!(same_bits(&x.velocity_mps, &y.velocity_mps));
            assert!(same_bits(&x.accel_mps2, &y.accel_mps2));
        }
        (None, None) => {}
        _ => panic!("truth presence differs"),
    }
    let mut ma = a.metadata.clone();
    let mut mb = b.metadata.clone();
    ma.sort();
    mb.sort();
    assert_eq!(ma, mb, "metadata");
}

/// Writes raw messages `(topic, schema name, log_time, json)` to `path` with the mcap crate
/// itself (schemas `{}`): files the strut-io writer would refuse to write. One channel a topic.
pub fn raw_mcap(path: &std::path::Path, msgs: &[(&str, &str, u64, &str)]) {
    let marked: Vec<_> = msgs
        .iter()
        .map(|&(t, s, lt, j)| (t, s, false, lt, j))
        .collect();
    raw_mcap_marked(path, &marked);
}

/// [`raw_mcap`] with a flag a message: its channel carries `strut_kf.role = decimated` (the
/// flag of a topic's first message counts).
pub fn raw_mcap_marked(path: &std::path::Path, msgs: &[(&str, &str, bool, u64, &str)]) {
    let mut channels: Vec<(&str, &str, bool)> = Vec::new();
    let mut indexed = Vec::with_capacity(msgs.len());
    for &(topic, schema, decimated, t, json) in msgs {
        let c = channels
            .iter()
            .position(|(tp, _, _)| *tp == topic)
            .unwrap_or_else(|| {
                channels.push((topic, schema, decimated));
                channels.len() - 1
            });
        indexed.push((c, t, json.to_owned()));
    }
    raw_mcap_channels(path, &channels, &[], &indexed);
}

/// Writes `msgs` `(channel, log_time, json)` on `channels` `(topic, schema name, decimated)`
/// (two channels may share a topic; `decimated` marks `strut_kf.role = decimated`) and the
/// metadata records `meta` `(name, key, value)`, with the mcap crate itself (schemas `{}`).
pub fn raw_mcap_channels(
    path: &std::path::Path,
    channels: &[(&str, &str, bool)],
    meta: &[(&str, &str, &str)],
    msgs: &[(usize, u64, String)],
) {
    use std::collections::BTreeMap;
    let f = std::fs::File::create(path).unwrap();
    let mut w = mcap::WriteOptions::new()
        .create(std::io::BufWriter::new(f))
        .unwrap();
    for (name, k, v) in meta {
        let metadata = BTreeMap::from([((*k).to_owned(), (*v).to_owned())]);
        w.write_metadata(&mcap::records::Metadata {
            name: (*name).to_owned(),
            metadata,
        })
        .unwrap();
    }
    let ids: Vec<u16> = channels
        .iter()
        .map(|(topic, schema, decimated)| {
            let sid = w.add_schema(schema, "jsonschema", b"{}").unwrap();
            let mut cmeta = BTreeMap::new();
            if *decimated {
                cmeta.insert("strut_kf.role".to_owned(), "decimated".to_owned());
            }
            w.add_channel(sid, topic, "json", &cmeta).unwrap()
        })
        .collect();
    let mut seq = vec![0u32; channels.len()];
    for (c, t, json) in msgs {
        let header = mcap::records::MessageHeader {
            channel_id: ids[*c],
            sequence: seq[*c],
            log_time: *t,
            publish_time: *t,
        };
        seq[*c] += 1;
        w.write_to_known_channel(&header, json.as_bytes()).unwrap();
    }
    w.finish().unwrap();
}
