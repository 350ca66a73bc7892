//! Units of CSV columns and exact parsing of their cells into SI values.

use std::fmt;
use std::str::FromStr;

/// Standard gravity, m/s² (the unit `g`).
pub const STANDARD_GRAVITY_MPS2: f64 = 9.806_65;

/// The unit of a time column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum TimeUnit {
    /// Seconds (a decimal number, any origin).
    S,
    /// Milliseconds.
    Ms,
    /// Microseconds.
    Us,
    /// Nanoseconds.
    Ns,
    /// ISO 8601 / RFC 3339 date and time (`2024-05-01T12:00:00.5Z`, `+02:00`; no offset = UTC).
    Iso8601,
}

impl TimeUnit {
    /// Nanoseconds per unit (ISO 8601: 1, it is parsed to ns directly).
    fn ns_per_unit(self) -> i128 {
        match self {
            TimeUnit::S => 1_000_000_000,
            TimeUnit::Ms => 1_000_000,
            TimeUnit::Us => 1_000,
            TimeUnit::Ns | TimeUnit::Iso8601 => 1,
        }
    }

    /// The cell as ns on the file's clock, exactly for decimal numbers (no float rounding of
    /// epoch times), or why it is not a time.
    pub fn parse_ns(self, cell: &str) -> Result<i128, String> {
        match self {
            TimeUnit::Iso8601 => parse_iso8601_ns(cell),
            u => parse_decimal_scaled(cell, u.ns_per_unit()),
        }
    }
}

impl FromStr for TimeUnit {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s {
            "s" => TimeUnit::S,
            "ms" => TimeUnit::Ms,
            "us" | "µs" => TimeUnit::Us,
            "ns" => TimeUnit::Ns,
            "iso8601" | "iso" | "rfc3339" => TimeUnit::Iso8601,
            _ => {
                return Err(format!(
                    "time unit {s:?}: expected s, ms, us, ns or iso8601"
                ));
            }
        })
    }
}

impl fmt::Display for TimeUnit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            TimeUnit::S => "s",
            TimeUnit::Ms => "ms",
            TimeUnit::Us => "us",
            TimeUnit::Ns => "ns",
            TimeUnit::Iso8601 => "iso8601",
        })
    }
}

/// The unit of an acceleration column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum AccelUnit {
    /// m/s².
    Mps2,
    /// mm/s² (Klipper's ADXL345 files).
    Mmps2,
    /// Standard gravity, 9.80665 m/s².
    G,
}

impl AccelUnit {
    /// m/s² per unit.
    pub fn mps2_per_unit(self) -> f64 {
        match self {
            AccelUnit::Mps2 => 1.0,
            AccelUnit::Mmps2 => 1e-3,
            AccelUnit::G => STANDARD_GRAVITY_MPS2,
        }
    }
}

impl FromStr for AccelUnit {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s {
            "m/s2" | "m/s^2" | "m/s²" | "mps2" => AccelUnit::Mps2,
            "mm/s2" | "mm/s^2" | "mm/s²" | "mmps2" => AccelUnit::Mmps2,
            "g" => AccelUnit::G,
            _ => {
                return Err(format!(
                    "acceleration unit {s:?}: expected m/s2, mm/s2 or g"
                ));
            }
        })
    }
}

impl fmt::Display for AccelUnit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            AccelUnit::Mps2 => "m/s2",
            AccelUnit::Mmps2 => "mm/s2",
            AccelUnit::G => "g",
        })
    }
}

/// The unit of a position column.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum PositionUnit {
    /// Metres.
    M,
    /// Millimetres.
    Mm,
    /// Micrometres.
    Um,
    /// Encoder counts (integers) of `step_m` metres each; the counts are kept.
    Counts {
        /// Metres per count.
        step_m: f64,
    },
}

impl PositionUnit {
    /// Metres per unit.
    pub fn m_per_unit(self) -> f64 {
        match self {
            PositionUnit::M => 1.0,
            PositionUnit::Mm => 1e-3,
            PositionUnit::Um => 1e-6,
            PositionUnit::Counts { step_m } => step_m,
        }
    }
}

impl FromStr for PositionUnit {
    type Err = String;
    /// `m`, `mm`, `um`, or `counts:STEP_M` (metres per count).
    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s {
            "m" => PositionUnit::M,
            "mm" => PositionUnit::Mm,
            "um" | "µm" => PositionUnit::Um,
            _ => match s.strip_prefix("counts:") {
                Some(step) => {
                    let step_m: f64 = step
                        .parse()
                        .map_err(|_| format!("counts step {step:?} is not a number of metres"))?;
                    if !(step_m.is_finite() && step_m > 0.0) {
                        return Err(format!("counts step {step_m} m must be finite and > 0"));
                    }
                    PositionUnit::Counts { step_m }
                }
                None => {
                    return Err(format!(
                        "position unit {s:?}: expected m, mm, um or counts:STEP_M (e.g. counts:3.333e-6)"
                    ));
                }
            },
        })
    }
}

impl fmt::Display for PositionUnit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PositionUnit::M => f.write_str("m"),
            PositionUnit::Mm => f.write_str("mm"),
            PositionUnit::Um => f.write_str("um"),
            PositionUnit::Counts { step_m } => write!(f, "counts:{step_m:?}"),
        }
    }
}

/// A decimal number (`-12.5`, `1700000000.123456789`, `3e-3`) times `scale`, rounded to an
/// integer: exact for plain decimals, through f64 for exponents.
fn parse_decimal_scaled(cell: &str, scale: i128) -> Result<i128, String> {
    let s = cell.trim();
    let bad = || format!("{s:?} is not a number");
    if s.bytes().any(|b| b == b'e' || b == b'E') {
        let v: f64 = s.parse().map_err(|_| bad())?;
        let x = v * scale as f64;
        if !x.is_finite() || x.abs() > 9.0e27 {
            return Err(format!("{s:?} is not a finite time"));
        }
        return Ok(x.round() as i128);
    }
    let (neg, digits) = match s.as_bytes().first() {
        Some(b'-') => (true, &s[1..]),
        Some(b'+') => (false, &s[1..]),
        _ => (false, s),
    };
    let (int, frac) = match digits.bytes().position(|b| b == b'.') {
        Some(i) => (&digits[..i], &digits[i + 1..]),
        None => (digits, ""),
    };
    if (int.is_empty() && frac.is_empty())
        || !int.bytes().all(|b| b.is_ascii_digit())
        || !frac.bytes().all(|b| b.is_ascii_digit())
        || int.len() > 27
    {
        return Err(bad());
    }
    // At most 27 digits: below 10^27, no overflow of i128 (digit by digit, no i128 parse).
    let mut v: i128 = 0;
    for b in int.bytes() {
        v = v * 10 + i128::from(b - b'0');
    }
    v = v.checked_mul(scale).ok_or_else(bad)?;
    // The fraction: `k` digits resolve one unit of `scale` (a power of ten); the next digit
    // rounds half up. (`ilog10`, not a loop of i128 divisions: this runs on every row.)
    let k = if scale >= 10 {
        scale.ilog10() as usize
    } else {
        0
    };
    let (head, tail) = frac.split_at(frac.len().min(k));
    let mut f: i128 = 0;
    for b in head.bytes() {
        f = f * 10 + i128::from(b - b'0');
    }
    for _ in head.len()..k {
        f *= 10;
    }
    if tail.as_bytes().first().is_some_and(|&b| b >= b'5') {
        f += 1;
    }
    v += f;
    Ok(if neg { -v } else { v })
}

/// Days since 1970-01-01 of a proleptic Gregorian date.
fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// `YYYY-MM-DD[T ]HH:MM:SS[.fff…][Z|±HH:MM|±HHMM]` as ns since the epoch (no offset = UTC).
fn parse_iso8601_ns(cell: &str) -> Result<i128, String> {
    let s = cell.trim();
    let bad =
        || format!("{s:?} is not an ISO 8601 date and time (YYYY-MM-DDTHH:MM:SS[.f][Z|±HH:MM])");
    let b = s.as_bytes();
    if b.len() < 19 || b[4] != b'-' || b[7] != b'-' || !matches!(b[10], b'T' | b't' | b' ') {
        return Err(bad());
    }
    if b[13] != b':' || b[16] != b':' {
        return Err(bad());
    }
    let num = |r: std::ops::Range<usize>| -> Result<i64, String> {
        let t = &s[r];
        if t.bytes().all(|c| c.is_ascii_digit()) {
            t.parse::<i64>().map_err(|_| bad())
        } else {
            Err(bad())
        }
    };
    let (y, mo, d) = (num(0..4)?, num(5..7)?, num(8..10)?);
    let (h, mi, sec) = (num(11..13)?, num(14..16)?, num(17..19)?);
    let days_in_month = match mo {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
        4 | 6 | 9 | 11 => 30,
        2 if (y % 4 == 0 && y % 100 != 0) || y % 400 == 0 => 29,
        2 => 28,
        _ => return Err(bad()),
    };
    if d < 1 || d > days_in_month || h > 23 || mi > 59 || sec > 60 {
        return Err(bad());
    }
    let mut rest = &s[19..];
    let mut frac_ns: i128 = 0;
    if let Some(r) = rest.strip_prefix(['.', ',']) {
        let n = r.bytes().take_while(u8::is_ascii_digit).count();
        if n == 0 {
            return Err(bad());
        }
        frac_ns = parse_decimal_scaled(&format!("0.{}", &r[..n]), 1_000_000_000)?;
        rest = &r[n..];
    }
    let offset_s: i64 = match rest {
        "" | "Z" | "z" => 0,
        _ => {
            let sign = match rest.as_bytes()[0] {
                b'+' => 1,
                b'-' => -1,
                _ => return Err(bad()),
            };
            let o = rest[1..].replace(':', "");
            if o.len() != 4 || !o.bytes().all(|c| c.is_ascii_digit()) {
                return Err(bad());
            }
            let (oh, om) = (
                o[..2].parse::<i64>().map_err(|_| bad())?,
                o[2..].parse::<i64>().map_err(|_| bad())?,
            );
            sign * (oh * 3600 + om * 60)
        }
    };
    let secs = days_from_civil(y, mo, d) * 86_400 + h * 3600 + mi * 60 + sec - offset_s;
    Ok(i128::from(secs) * 1_000_000_000 + frac_ns)
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact unit factors
mod tests {
    use super::*;

    #[test]
    fn decimal_times_are_exact() {
        let s = TimeUnit::S;
        assert_eq!(
            s.parse_ns("1700000000.123456789"),
            Ok(1_700_000_000_123_456_789)
        );
        assert_eq!(s.parse_ns("0.0005"), Ok(500_000));
        assert_eq!(s.parse_ns("-1.5"), Ok(-1_500_000_000));
        assert_eq!(s.parse_ns("2e-3"), Ok(2_000_000));
        assert_eq!(s.parse_ns(".25"), Ok(250_000_000));
        assert_eq!(TimeUnit::Ms.parse_ns("1.0000015"), Ok(1_000_002));
        assert_eq!(TimeUnit::Us.parse_ns("12"), Ok(12_000));
        assert_eq!(TimeUnit::Ns.parse_ns("7"), Ok(7));
        for bad in ["", "-", "1.2.3", "abc", "1,5", "nan"] {
            assert!(s.parse_ns(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn iso8601_times() {
        let u = TimeUnit::Iso8601;
        assert_eq!(u.parse_ns("1970-01-01T00:00:00Z"), Ok(0));
        assert_eq!(
            u.parse_ns("2023-11-14T22:13:20.5Z"),
            Ok(1_700_000_000_500_000_000)
        );
        assert_eq!(
            u.parse_ns("2023-11-15 00:13:20+02:00"),
            Ok(1_700_000_000_000_000_000)
        );
        assert_eq!(
            u.parse_ns("2024-02-29T00:00:00"),
            Ok(1_709_164_800_000_000_000)
        );
        for bad in [
            "2023-02-29T00:00:00",
            "2023-11-14",
            "2023-11-14T25:00:00",
            "x",
        ] {
            assert!(u.parse_ns(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn units_parse_and_convert() {
        assert_eq!("mm/s2".parse::<AccelUnit>().unwrap().mps2_per_unit(), 1e-3);
        assert_eq!("g".parse::<AccelUnit>().unwrap().mps2_per_unit(), 9.806_65);
        assert_eq!(
            "counts:5e-6".parse::<PositionUnit>(),
            Ok(PositionUnit::Counts { step_m: 5e-6 })
        );
        assert!("counts:0".parse::<PositionUnit>().is_err());
        assert!("inch".parse::<PositionUnit>().is_err());
    }
}
