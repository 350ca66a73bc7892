//! A fast path for the JSON the strut-io writer itself writes: the message shapes of
//! `/S/accel`, `/S/accel_block`, `/S/encoder` and `/S/reference` with their keys in the
//! writer's order and no whitespace.
//!
//! Anything else — other key orders, whitespace, unknown keys, escapes, a number out of range —
//! returns `None` and the caller parses the message with serde_json, which then gives the
//! value or the error it always gave. So this path only ever accepts messages serde_json
//! accepts too, and returns the same values: numbers are checked against the JSON grammar and
//! parsed by `f64::from_str`, which rounds correctly, as serde_json's `float_roundtrip` does.

use crate::schema::{AccelBlockIn, AccelMsg, EncoderMsg, ReferenceMsg, Timestamp};

struct Cur<'a> {
    /// The message, checked as UTF-8 once (numbers are sliced out of it).
    s: &'a str,
    b: &'a [u8],
    i: usize,
}

impl<'a> Cur<'a> {
    fn new(b: &'a [u8]) -> Option<Self> {
        let s = std::str::from_utf8(b).ok()?;
        Some(Cur {
            s,
            b: s.as_bytes(),
            i: 0,
        })
    }

    fn lit(&mut self, s: &[u8]) -> Option<()> {
        if self.b.get(self.i..self.i + s.len())? == s {
            self.i += s.len();
            Some(())
        } else {
            None
        }
    }

    /// `s` if it comes next (then consumed).
    fn peek_lit(&mut self, s: &[u8]) -> bool {
        self.lit(s).is_some()
    }

    fn byte(&self) -> Option<u8> {
        self.b.get(self.i).copied()
    }

    fn digits(&mut self) -> usize {
        let start = self.i;
        while self.byte().is_some_and(|c| c.is_ascii_digit()) {
            self.i += 1;
        }
        self.i - start
    }

    /// A JSON integer without sign that fits a u64.
    fn u64(&mut self) -> Option<u64> {
        let start = self.i;
        let n = self.digits();
        if n == 0 || n > 20 || (n > 1 && self.b[start] == b'0') {
            return None;
        }
        // Followed by a fraction or exponent it is not an integer for serde.
        if matches!(self.byte(), Some(b'.' | b'e' | b'E')) {
            return None;
        }
        let mut v: u64 = 0;
        for &c in &self.b[start..self.i] {
            v = v.checked_mul(10)?.checked_add(u64::from(c - b'0'))?;
        }
        Some(v)
    }

    fn i64(&mut self) -> Option<i64> {
        let neg = self.peek_lit(b"-");
        let v = self.u64()?;
        if neg {
            0i64.checked_sub_unsigned(v)
        } else {
            i64::try_from(v).ok()
        }
    }

    /// A JSON number (`-?(0|[1-9][0-9]*)(\.[0-9]+)?([eE][+-]?[0-9]+)?`) as a finite f64.
    fn f64(&mut self) -> Option<f64> {
        let start = self.i;
        self.peek_lit(b"-");
        let int_start = self.i;
        let n = self.digits();
        if n == 0 || (n > 1 && self.b[int_start] == b'0') {
            return None;
        }
        if self.peek_lit(b".") && self.digits() == 0 {
            return None;
        }
        if matches!(self.byte(), Some(b'e' | b'E')) {
            self.i += 1;
            if matches!(self.byte(), Some(b'+' | b'-')) {
                self.i += 1;
            }
            if self.digits() == 0 {
                return None;
            }
        }
        // ASCII from `start` to `i`, so both are character boundaries.
        let v: f64 = self.s.get(start..self.i)?.parse().ok()?;
        // serde_json refuses numbers beyond f64's range; let it say so.
        v.is_finite().then_some(v)
    }

    fn bool(&mut self) -> Option<bool> {
        if self.peek_lit(b"true") {
            Some(true)
        } else if self.peek_lit(b"false") {
            Some(false)
        } else {
            None
        }
    }

    fn array<T>(&mut self, mut item: impl FnMut(&mut Self) -> Option<T>) -> Option<Vec<T>> {
        self.lit(b"[")?;
        let mut out = Vec::new();
        if self.peek_lit(b"]") {
            return Some(out);
        }
        loop {
            out.push(item(self)?);
            match self.byte()? {
                b',' => self.i += 1,
                b']' => {
                    self.i += 1;
                    return Some(out);
                }
                _ => return None,
            }
        }
    }

    fn timestamp(&mut self) -> Option<Timestamp> {
        self.lit(br#"{"timestamp":{"sec":"#)?;
        let sec = self.u64()?;
        self.lit(br#","nsec":"#)?;
        let nsec = u32::try_from(self.u64()?).ok()?;
        self.lit(b"}")?;
        Some(Timestamp { sec, nsec })
    }

    fn end(&mut self) -> Option<()> {
        self.lit(b"}")?;
        (self.i == self.b.len()).then_some(())
    }
}

pub(crate) fn accel(data: &[u8]) -> Option<AccelMsg> {
    let mut c = Cur::new(data)?;
    let timestamp = c.timestamp()?;
    c.lit(br#","accel_mps2":"#)?;
    let accel_mps2 = c.f64()?;
    let opt = |c: &mut Cur<'_>, key: &[u8]| -> Option<Option<f64>> {
        if c.peek_lit(key) {
            c.f64().map(Some)
        } else {
            Some(None)
        }
    };
    let cross_y_mps2 = opt(&mut c, br#","cross_y_mps2":"#)?;
    let cross_z_mps2 = opt(&mut c, br#","cross_z_mps2":"#)?;
    let temperature_c = opt(&mut c, br#","temperature_c":"#)?;
    c.lit(br#","valid":"#)?;
    let valid = c.bool()?;
    c.end()?;
    Some(AccelMsg {
        timestamp,
        accel_mps2,
        cross_y_mps2,
        cross_z_mps2,
        temperature_c,
        valid,
    })
}

pub(crate) fn accel_block(data: &[u8]) -> Option<AccelBlockIn> {
    let mut c = Cur::new(data)?;
    let timestamp = c.timestamp()?;
    c.lit(br#","period_ns":"#)?;
    let period_ns = c.u64()?;
    c.lit(br#","accel_mps2":"#)?;
    let accel_mps2 = c.array(Cur::f64)?;
    let opt = |c: &mut Cur<'_>, key: &[u8]| -> Option<Option<Vec<f64>>> {
        if c.peek_lit(key) {
            c.array(Cur::f64).map(Some)
        } else {
            Some(None)
        }
    };
    let cross_y_mps2 = opt(&mut c, br#","cross_y_mps2":"#)?;
    let cross_z_mps2 = opt(&mut c, br#","cross_z_mps2":"#)?;
    let temperature_c = opt(&mut c, br#","temperature_c":"#)?;
    c.lit(br#","valid":"#)?;
    let valid = c.array(Cur::bool)?;
    c.end()?;
    Some(AccelBlockIn {
        timestamp,
        period_ns,
        accel_mps2,
        cross_y_mps2,
        cross_z_mps2,
        temperature_c,
        valid,
    })
}

pub(crate) fn encoder(data: &[u8]) -> Option<EncoderMsg> {
    let mut c = Cur::new(data)?;
    let timestamp = c.timestamp()?;
    c.lit(br#","position_m":"#)?;
    let position_m = c.f64()?;
    let count = if c.peek_lit(br#","count":"#) {
        Some(c.i64()?)
    } else {
        None
    };
    c.lit(br#","valid":"#)?;
    let valid = c.bool()?;
    c.end()?;
    Some(EncoderMsg {
        timestamp,
        position_m,
        count,
        valid,
    })
}

pub(crate) fn reference(data: &[u8]) -> Option<ReferenceMsg> {
    let mut c = Cur::new(data)?;
    let timestamp = c.timestamp()?;
    c.lit(br#","position_m":"#)?;
    let position_m = c.f64()?;
    c.lit(br#","valid":"#)?;
    let valid = c.bool()?;
    c.end()?;
    Some(ReferenceMsg {
        timestamp,
        position_m,
        valid,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn serde_accel(s: &str) -> Option<AccelMsg> {
        serde_json::from_str(s).ok()
    }

    /// Whatever the fast path accepts, serde_json accepts with the same values.
    fn agree(s: &str) {
        if let Some(f) = accel(s.as_bytes()) {
            let g = serde_accel(s).unwrap_or_else(|| panic!("serde refuses {s}"));
            assert_eq!(f.timestamp, g.timestamp, "{s}");
            assert_eq!(f.accel_mps2.to_bits(), g.accel_mps2.to_bits(), "{s}");
            assert_eq!(
                f.cross_y_mps2.map(f64::to_bits),
                g.cross_y_mps2.map(f64::to_bits)
            );
            assert_eq!(f.valid, g.valid, "{s}");
        }
    }

    #[test]
    fn the_writer_shapes_parse_and_agree_with_serde() {
        let ok = r#"{"timestamp":{"sec":12,"nsec":345},"accel_mps2":-0.125,"valid":true}"#;
        assert!(accel(ok.as_bytes()).is_some());
        agree(ok);
        let cross = r#"{"timestamp":{"sec":0,"nsec":0},"accel_mps2":1e-300,"cross_y_mps2":5e-324,"cross_z_mps2":-0.0,"temperature_c":25.0,"valid":false}"#;
        assert!(accel(cross.as_bytes()).is_some());
        agree(cross);
        let b = r#"{"timestamp":{"sec":1,"nsec":2},"period_ns":100,"accel_mps2":[1.5,-2,3E+2],"valid":[true,false,true]}"#;
        let blk = accel_block(b.as_bytes()).unwrap();
        let s: AccelBlockIn = serde_json::from_str(b).unwrap();
        assert_eq!(blk.accel_mps2, s.accel_mps2);
        assert_eq!(blk.valid, s.valid);
        let e = r#"{"timestamp":{"sec":1,"nsec":2},"position_m":3.3e-6,"count":-9223372036854775808,"valid":true}"#;
        assert_eq!(encoder(e.as_bytes()).unwrap().count, Some(i64::MIN));
        let r = r#"{"timestamp":{"sec":1,"nsec":2},"position_m":0.1,"valid":false}"#;
        assert!(!reference(r.as_bytes()).unwrap().valid);
    }

    #[test]
    fn anything_unusual_falls_back_to_serde() {
        for s in [
            r#"{"timestamp":{"sec":1,"nsec":2},"accel_mps2":1.0,"valid":true} "#,
            r#"{ "timestamp":{"sec":1,"nsec":2},"accel_mps2":1.0,"valid":true}"#,
            r#"{"timestamp":{"sec":1,"nsec":2},"valid":true,"accel_mps2":1.0}"#,
            r#"{"timestamp":{"sec":1,"nsec":2},"accel_mps2":1.0,"valid":true,"x":1}"#,
            r#"{"timestamp":{"sec":1,"nsec":2},"accel_mps2":NaN,"valid":true}"#,
            r#"{"timestamp":{"sec":1,"nsec":2},"accel_mps2":1e400,"valid":true}"#,
            r#"{"timestamp":{"sec":1,"nsec":2},"accel_mps2":01,"valid":true}"#,
            r#"{"timestamp":{"sec":1,"nsec":2},"accel_mps2":1.,"valid":true}"#,
            r#"{"timestamp":{"sec":1,"nsec":2},"accel_mps2":.5,"valid":true}"#,
            r#"{"timestamp":{"sec":1,"nsec":2},"accel_mps2":+1,"valid":true}"#,
            r#"{"timestamp":{"sec":1,"nsec":2},"accel_mps2":inf,"valid":true}"#,
            r#"{"timestamp":{"sec":1,"nsec":2},"accel_mps2":1e,"valid":true}"#,
            r#"{"timestamp":{"sec":1.5,"nsec":2},"accel_mps2":1,"valid":true}"#,
            r#"{"timestamp":{"sec":-1,"nsec":2},"accel_mps2":1,"valid":true}"#,
            r#"{"timestamp":{"sec":18446744073709551616,"nsec":2},"accel_mps2":1,"valid":true}"#,
            r#"{"timestamp":{"sec":1,"nsec":4294967296},"accel_mps2":1,"valid":true}"#,
            r#"{"timestamp":{"sec":1,"nsec":2},"accel_mps2":1,"valid":1}"#,
            r#"{"timestamp":{"sec":1,"nsec":2},"accel_mps2":1,"valid":true"#,
            r#"{"timestamp":{"sec":1,"nsec":2},"accel_mps2":1,"valid":true}}"#,
        ] {
            assert!(accel(s.as_bytes()).is_none(), "{s}");
        }
        for b in [
            r#"{"timestamp":{"sec":1,"nsec":2},"period_ns":1,"accel_mps2":[1,],"valid":[true]}"#,
            r#"{"timestamp":{"sec":1,"nsec":2},"period_ns":1,"accel_mps2":[1 ],"valid":[true]}"#,
            r#"{"timestamp":{"sec":1,"nsec":2},"period_ns":1.0,"accel_mps2":[1],"valid":[true]}"#,
            r#"{"timestamp":{"sec":1,"nsec":2},"period_ns":1,"accel_mps2":[null],"valid":[true]}"#,
        ] {
            assert!(accel_block(b.as_bytes()).is_none(), "{b}");
        }
        let e = r#"{"timestamp":{"sec":1,"nsec":2},"position_m":1,"count":9223372036854775808,"valid":true}"#;
        assert!(encoder(e.as_bytes()).is_none());
    }

    #[test]
    fn random_numbers_parse_as_serde_parses_them() {
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        for _ in 0..100_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = f64::from_bits(x);
            if !v.is_finite() {
                continue;
            }
            for text in [
                serde_json::to_string(&v).unwrap(),
                format!("{v:e}"),
                format!("{v:.3e}"),
            ] {
                let s = format!(
                    r#"{{"timestamp":{{"sec":1,"nsec":2}},"accel_mps2":{text},"valid":true}}"#
                );
                agree(&s);
            }
        }
    }
}
