//! The hand-written JSON encoders of the hot messages (`StrutEstimateBlock`), byte-identical to serde's.

use super::writer::EstPending;
use crate::schema::Timestamp;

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
        // Flag names go through serde_json, which escapes whatever a caller put there.
        let _ = serde_json::to_writer(&mut *buf, &s.flags);
    }
    buf.extend_from_slice(b"]}");
}
