//! Whole-file reading: [`read_recording`], [`read_run`], [`read_run_with`] and [`read_estimates`].

use super::ReadOptions;
use super::decoding::Decoder;
use super::decoding::Item;
use crate::error::IoError;
use crate::schema::AccelSample;
use crate::schema::EstimateSample;
use crate::schema::TopicKind;
use std::collections::HashMap;
use std::path::Path;
use strut_kf::strut::run::AccelStream;
use strut_kf::strut::run::PositionStream;
use strut_kf::strut::run::Run;
use strut_kf::strut::run::Truth;

/// Everything a file holds for its struts, read into memory.
#[derive(Debug, Default)]
#[non_exhaustive]
pub struct Recording {
    /// One run a strut, in the order of the file's `strut_kf.struts` list.
    pub runs: Vec<Run>,
    /// Estimates of each strut that has an `/S/estimate` topic: `(strut, [(t_ns, estimate)])`.
    pub estimates: Vec<(String, Vec<(u64, EstimateSample)>)>,
    /// Every metadata record: `(record name, key/values)`, reserved keys included.
    pub metadata: Vec<(String, Vec<(String, String)>)>,
    /// With [`ReadOptions::allow_truncated`]: the [`IoError::Truncated`] that ended reading.
    pub truncated: Option<IoError>,
}

impl Recording {
    /// The run of `strut`, if the file has it.
    pub fn run(&self, strut: &str) -> Option<&Run> {
        self.runs.iter().find(|r| r.strut == strut)
    }
}

#[derive(Default)]
pub(super) struct Builder {
    accel: AccelStream,
    encoder: PositionStream,
    reference: Option<PositionStream>,
    truth: Option<Truth>,
    estimates: Option<Vec<(u64, EstimateSample)>>,
}

pub(super) fn push_accel(a: &mut AccelStream, t: u64, s: &AccelSample) {
    if a.t_ns.is_empty() {
        a.cross_y_mps2 = s.cross_y_mps2.map(|_| Vec::new());
        a.cross_z_mps2 = s.cross_z_mps2.map(|_| Vec::new());
        a.temperature_c = s.temperature_c.map(|_| Vec::new());
    }
    a.t_ns.push(t);
    a.accel_mps2.push(s.accel_mps2);
    a.valid.push(s.valid);
    for (col, v) in [
        (&mut a.cross_y_mps2, s.cross_y_mps2),
        (&mut a.cross_z_mps2, s.cross_z_mps2),
        (&mut a.temperature_c, s.temperature_c),
    ] {
        if let (Some(c), Some(v)) = (col.as_mut(), v) {
            c.push(v);
        }
    }
}

pub(super) fn push_position(
    p: &mut PositionStream,
    t: u64,
    position_m: f64,
    count: Option<i64>,
    valid: bool,
) {
    if p.t_ns.is_empty() {
        p.count = count.map(|_| Vec::new());
    }
    p.t_ns.push(t);
    p.position_m.push(position_m);
    p.valid.push(valid);
    if let (Some(c), Some(v)) = (p.count.as_mut(), count) {
        c.push(v);
    }
}

/// Reads every strut of a file (or only `strut`) into memory.
///
/// A strut's reference / truth is `Some` when the file has a `/S/reference` / `/S/truth`
/// channel, even an empty one. Samples come back exactly as stored: valid samples bit for bit as
/// written, invalid ones with the stored finite value (0.0 where the writer got NaN/∞).
#[allow(clippy::too_many_lines)] // one pass, then the assembly of the runs
pub fn read_recording(
    path: impl AsRef<Path>,
    strut: Option<&str>,
    opts: &ReadOptions,
) -> Result<Recording, IoError> {
    let mut dec = Decoder::open(path.as_ref(), strut, opts)?;
    let mut builders: HashMap<String, Builder> = HashMap::new();
    let mut truncated = None;
    while let Some(r) = dec.next() {
        let (chan, item) = match r {
            Ok(x) => x,
            Err(e @ IoError::Truncated { .. }) if opts.allow_truncated => {
                truncated = Some(e);
                break;
            }
            Err(e) => return Err(e),
        };
        let Some((s, _)) = &chan.role else { continue };
        let b = builders.entry(s.clone()).or_default();
        match item {
            Item::Accel(t, a) => push_accel(&mut b.accel, t, &a),
            Item::Block(blk) => {
                for i in 0..blk.len() {
                    if let Some(a) = blk.sample(i) {
                        push_accel(&mut b.accel, blk.t_ns(i), &a);
                    }
                }
            }
            Item::Encoder(t, e) => push_position(&mut b.encoder, t, e.position_m, e.count, e.valid),
            Item::Reference(t, r) => push_position(
                b.reference.get_or_insert_with(PositionStream::default),
                t,
                r.position_m,
                None,
                r.valid,
            ),
            Item::Truth(t, x) => {
                let tr = b.truth.get_or_insert_with(Truth::default);
                tr.t_ns.push(t);
                tr.position_m.push(x.position_m);
                tr.velocity_mps.push(x.velocity_mps);
                tr.accel_mps2.push(x.accel_mps2);
            }
            Item::Estimate(t, e) => b.estimates.get_or_insert_with(Vec::new).push((t, e)),
            Item::EstimateBlock(v) => b.estimates.get_or_insert_with(Vec::new).extend(v),
        }
    }
    // Channels without messages still say which streams a strut has.
    for c in &dec.raw.seen {
        if let Some((s, kind)) = &c.role {
            if strut.is_some_and(|f| f != s) {
                continue;
            }
            let b = builders.entry(s.clone()).or_default();
            match kind {
                TopicKind::Reference => {
                    b.reference.get_or_insert_with(PositionStream::default);
                }
                TopicKind::Truth => {
                    b.truth.get_or_insert_with(Truth::default);
                }
                TopicKind::Estimate | TopicKind::EstimateBlock => {
                    b.estimates.get_or_insert_with(Vec::new);
                }
                _ => {}
            }
        }
    }
    let mut names = dec.struts();
    if let Some(f) = strut {
        names.retain(|n| n == f);
        if names.is_empty() && !builders.contains_key(f) {
            return Err(dec.not_found(Some(f)));
        }
        if names.is_empty() {
            names.push(f.to_owned());
        }
    } else if names.is_empty() {
        return Err(dec.not_found(None));
    }
    let mut rec = Recording {
        truncated,
        metadata: dec
            .metadata
            .iter()
            .map(|m| {
                (
                    m.name.clone(),
                    m.metadata
                        .iter()
                        .map(|(k, v)| (k.clone(), v.clone()))
                        .collect(),
                )
            })
            .collect(),
        ..Recording::default()
    };
    for name in names {
        let b = builders.remove(&name).unwrap_or_default();
        if let Some(e) = b.estimates {
            rec.estimates.push((name.clone(), e));
        }
        rec.runs.push(Run {
            metadata: dec.strut_metadata(&name),
            strut: name,
            accel: b.accel,
            encoder: b.encoder,
            reference: b.reference,
            truth: b.truth,
        });
    }
    Ok(rec)
}

/// Reads the run of one strut (strict: a truncated file is an error).
pub fn read_run(path: impl AsRef<Path>, strut: &str) -> Result<Run, IoError> {
    read_run_with(path, strut, &ReadOptions::default()).map(|(run, _)| run)
}

/// Reads the run of one strut with options; the second value is the truncation, if
/// `allow_truncated` let one pass.
pub fn read_run_with(
    path: impl AsRef<Path>,
    strut: &str,
    opts: &ReadOptions,
) -> Result<(Run, Option<IoError>), IoError> {
    let path = path.as_ref();
    let mut rec = read_recording(path, Some(strut), opts)?;
    let i = rec.runs.iter().position(|r| r.strut == strut);
    match i {
        Some(i) => Ok((rec.runs.swap_remove(i), rec.truncated.take())),
        None => Err(IoError::StrutNotFound {
            path: path.to_path_buf(),
            strut: strut.to_owned(),
            available: rec.runs.iter().map(|r| r.strut.clone()).collect(),
        }),
    }
}

/// Reads the estimates of one strut (empty when the file has none).
pub fn read_estimates(
    path: impl AsRef<Path>,
    strut: &str,
) -> Result<Vec<(u64, EstimateSample)>, IoError> {
    let rec = read_recording(path, Some(strut), &ReadOptions::default())?;
    Ok(rec
        .estimates
        .into_iter()
        .find(|(s, _)| s == strut)
        .map(|(_, e)| e)
        .unwrap_or_default())
}
