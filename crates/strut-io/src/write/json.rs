//! The hand-written JSON encoders of the hot messages (`StrutEstimateBlock`, `StrutEstimate`),
//! byte-identical to serde's (tests below compare them).

use super::writer::EstPending;
use crate::schema::{EstimateOut, Timestamp};

/// Whether serde_json writes `name` unescaped: printable ASCII other than `"` and `\`.
fn plain(name: &str) -> bool {
    name.bytes()
        .all(|b| (0x20..0x7f).contains(&b) && b != b'"' && b != b'\\')
}

/// `["fix","gated"]`: a list of flag names as serde_json writes it. The names of the core's
/// flags need no escaping and are copied as they are; anything else goes through serde_json.
pub(super) fn push_flags(buf: &mut Vec<u8>, flags: &[String]) {
    if !flags.iter().all(|f| plain(f)) {
        let _ = serde_json::to_writer(&mut *buf, flags);
        return;
    }
    buf.push(b'[');
    for (i, f) in flags.iter().enumerate() {
        if i > 0 {
            buf.push(b',');
        }
        buf.push(b'"');
        buf.extend_from_slice(f.as_bytes());
        buf.push(b'"');
    }
    buf.push(b']');
}

/// `,"key":x` with `x` as serde_json writes a finite `f64` (`null` for a non-finite one).
fn push_f64(buf: &mut Vec<u8>, key: &str, x: f64) {
    use serde_json::ser::{CompactFormatter, Formatter};
    buf.extend_from_slice(b",\"");
    buf.extend_from_slice(key.as_bytes());
    buf.extend_from_slice(b"\":");
    if x.is_finite() {
        let _ = CompactFormatter.write_f64(buf, x);
    } else {
        buf.extend_from_slice(b"null");
    }
}

/// The JSON of a `strut_kf.StrutEstimate` message, as serde writes [`EstimateOut`] (the
/// `None` options left out): one estimate of a one-sample topic. `buf` is cleared first.
pub(super) fn encode_estimate(buf: &mut Vec<u8>, e: &EstimateOut<'_>) {
    use serde_json::ser::{CompactFormatter, Formatter};
    buf.clear();
    buf.extend_from_slice(b"{\"timestamp\":{\"sec\":");
    let _ = CompactFormatter.write_u64(buf, e.timestamp.sec);
    buf.extend_from_slice(b",\"nsec\":");
    let _ = CompactFormatter.write_u32(buf, e.timestamp.nsec);
    buf.push(b'}');
    push_f64(buf, "position_m", e.position_m);
    push_f64(buf, "velocity_mps", e.velocity_mps);
    push_f64(buf, "accel_bias_mps2", e.accel_bias_mps2);
    push_f64(buf, "sigma_position_m", e.sigma_position_m);
    push_f64(buf, "sigma_velocity_mps", e.sigma_velocity_mps);
    if let Some(v) = e.innovation_m {
        push_f64(buf, "innovation_m", v);
    }
    if let Some(v) = e.nis {
        push_f64(buf, "nis", v);
    }
    buf.extend_from_slice(b",\"flags\":");
    push_flags(buf, e.flags);
    buf.push(b'}');
}

pub(super) fn push_f64_array(buf: &mut Vec<u8>, key: &str, xs: impl Iterator<Item = f64>) {
    use serde_json::ser::{CompactFormatter, Formatter};
    buf.extend_from_slice(b",\"");
    buf.extend_from_slice(key.as_bytes());
    buf.extend_from_slice(b"\":[");
    for (i, x) in xs.enumerate() {
        if i > 0 {
            buf.push(b',');
        }
        let _ = CompactFormatter.write_f64(buf, x);
    }
    buf.push(b']');
}

pub(super) fn push_opt_array(buf: &mut Vec<u8>, key: &str, xs: impl Iterator<Item = Option<f64>>) {
    use serde_json::ser::{CompactFormatter, Formatter};
    buf.extend_from_slice(b",\"");
    buf.extend_from_slice(key.as_bytes());
    buf.extend_from_slice(b"\":[");
    for (i, x) in xs.enumerate() {
        if i > 0 {
            buf.push(b',');
        }
        match x {
            Some(x) => {
                let _ = CompactFormatter.write_f64(buf, x);
            }
            None => buf.extend_from_slice(b"null"),
        }
    }
    buf.push(b']');
}

/// The JSON of a `strut_kf.StrutEstimateBlock` message (every number finite).
pub(super) fn encode_estimate_block(buf: &mut Vec<u8>, p: &EstPending) {
    use serde_json::ser::{CompactFormatter, Formatter};
    let ts = Timestamp::from_ns(p.t0_ns);
    let e = &p.samples[..p.len];
    buf.clear();
    buf.extend_from_slice(b"{\"timestamp\":{\"sec\":");
    let _ = CompactFormatter.write_u64(buf, ts.sec);
    buf.extend_from_slice(b",\"nsec\":");
    let _ = CompactFormatter.write_u32(buf, ts.nsec);
    buf.extend_from_slice(b"},\"period_ns\":");
    let _ = CompactFormatter.write_u64(buf, p.period_ns);
    push_f64_array(buf, "position_m", e.iter().map(|s| s.position_m));
    push_f64_array(buf, "velocity_mps", e.iter().map(|s| s.velocity_mps));
    push_f64_array(buf, "accel_bias_mps2", e.iter().map(|s| s.accel_bias_mps2));
    push_f64_array(
        buf,
        "sigma_position_m",
        e.iter().map(|s| s.sigma_position_m),
    );
    push_f64_array(
        buf,
        "sigma_velocity_mps",
        e.iter().map(|s| s.sigma_velocity_mps),
    );
    push_opt_array(buf, "innovation_m", e.iter().map(|s| s.innovation_m));
    push_opt_array(buf, "nis", e.iter().map(|s| s.nis));
    buf.extend_from_slice(b",\"flags\":[");
    for (i, s) in e.iter().enumerate() {
        if i > 0 {
            buf.push(b',');
        }
        // Names that need escaping go through serde_json (push_flags).
        push_flags(buf, &s.flags);
    }
    buf.extend_from_slice(b"]}");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_written_estimate_json_is_serdes() {
        let odd = vec!["fix".to_owned(), "quote\"back\\slash\u{1}é".to_owned()];
        let plain_flags = vec!["fix".to_owned(), "gated".to_owned()];
        let none: Vec<String> = Vec::new();
        for flags in [&odd, &plain_flags, &none] {
            for (innovation_m, nis) in
                [(None, None), (Some(-1.5e-7), Some(0.25)), (Some(0.0), None)]
            {
                for x in [0.0, -0.0, 1e-300, 0.1, 123_456.789, -2.5e21, f64::MAX] {
                    let e = EstimateOut {
                        timestamp: Timestamp::from_ns(1_234_567_890_123),
                        position_m: x,
                        velocity_mps: -x,
                        accel_bias_mps2: x * 0.5,
                        sigma_position_m: 3e-6,
                        sigma_velocity_mps: 1.0 / 3.0,
                        innovation_m,
                        nis,
                        flags,
                    };
                    let mut buf = Vec::new();
                    encode_estimate(&mut buf, &e);
                    assert_eq!(
                        String::from_utf8(buf).unwrap(),
                        serde_json::to_string(&e).unwrap()
                    );
                }
            }
            let mut a = Vec::new();
            push_flags(&mut a, flags);
            assert_eq!(a, serde_json::to_vec(flags).unwrap());
        }
    }
}
