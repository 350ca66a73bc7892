//! Typed decoding: channels checked against the schema, messages decoded into samples, duplicates and order handled (`DuplicatePolicy`).

use super::DuplicatePolicy;
use super::ReadOptions;
use super::records::ChannelInfo;
use super::records::Raw;
use super::records::RawReader;
use crate::error::IoError;
use crate::schema;
use crate::schema::AccelBlock;
use crate::schema::AccelBlockIn;
use crate::schema::AccelMsg;
use crate::schema::AccelSample;
use crate::schema::EncoderMsg;
use crate::schema::EncoderSample;
use crate::schema::EstimateBlockIn;
use crate::schema::EstimateIn;
use crate::schema::EstimateSample;
use crate::schema::ReferenceMsg;
use crate::schema::ReferenceSample;
use crate::schema::Timestamp;
use crate::schema::TopicKind;
use crate::schema::TruthMsg;
use crate::schema::TruthSample;
use mcap::records::Metadata;
use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

/// A decoded strut-topic message.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Item {
    Accel(u64, AccelSample),
    Block(AccelBlock),
    Encoder(u64, EncoderSample),
    Reference(u64, ReferenceSample),
    Truth(u64, TruthSample),
    Estimate(u64, EstimateSample),
    /// `/S/estimate_block`, expanded: `(t_ns, estimate)` of each estimate (one or more).
    EstimateBlock(Vec<(u64, EstimateSample)>),
}

pub(super) fn decode_err(
    path: &Path,
    topic: &str,
    sequence: u32,
    log_time: u64,
    detail: String,
) -> IoError {
    IoError::Decode {
        path: path.to_path_buf(),
        topic: topic.to_owned(),
        sequence,
        log_time,
        detail,
    }
}

/// Decodes one message of a strut topic and checks its `timestamp` against `log_time`.
// One arm per topic kind; splitting it would only scatter the schema checks.
#[allow(clippy::too_many_lines)]
pub(crate) fn decode(
    path: &Path,
    kind: TopicKind,
    topic: &str,
    sequence: u32,
    log_time: u64,
    data: &[u8],
) -> Result<Item, IoError> {
    fn parse<'a, T: serde::Deserialize<'a>>(
        path: &Path,
        topic: &str,
        sequence: u32,
        log_time: u64,
        data: &'a [u8],
    ) -> Result<T, IoError> {
        serde_json::from_slice(data)
            .map_err(|e| decode_err(path, topic, sequence, log_time, e.to_string()))
    }
    let ts = |t: Timestamp| -> Result<u64, IoError> {
        let ns = t.to_ns().ok_or_else(|| {
            decode_err(
                path,
                topic,
                sequence,
                log_time,
                format!(
                    "timestamp {{sec: {}, nsec: {}}} out of range",
                    t.sec, t.nsec
                ),
            )
        })?;
        if ns != log_time {
            return Err(decode_err(
                path,
                topic,
                sequence,
                log_time,
                format!("timestamp ({ns} ns) differs from log_time"),
            ));
        }
        Ok(ns)
    };
    Ok(match kind {
        TopicKind::Accel => {
            let m: AccelMsg = match crate::fastjson::accel(data) {
                Some(m) => m,
                None => parse(path, topic, sequence, log_time, data)?,
            };
            Item::Accel(
                ts(m.timestamp)?,
                AccelSample {
                    accel_mps2: m.accel_mps2,
                    cross_y_mps2: m.cross_y_mps2,
                    cross_z_mps2: m.cross_z_mps2,
                    temperature_c: m.temperature_c,
                    valid: m.valid,
                },
            )
        }
        TopicKind::AccelBlock => {
            let m: AccelBlockIn = match crate::fastjson::accel_block(data) {
                Some(m) => m,
                None => parse(path, topic, sequence, log_time, data)?,
            };
            let t0_ns = ts(m.timestamp)?;
            let n = m.accel_mps2.len();
            let consistent = m.valid.len() == n
                && [&m.cross_y_mps2, &m.cross_z_mps2, &m.temperature_c]
                    .into_iter()
                    .flatten()
                    .all(|c| c.len() == n);
            if !consistent {
                return Err(decode_err(
                    path,
                    topic,
                    sequence,
                    log_time,
                    "block arrays differ in length".into(),
                ));
            }
            if n == 0 || (n > 1 && m.period_ns == 0) {
                return Err(decode_err(
                    path,
                    topic,
                    sequence,
                    log_time,
                    format!("block of {n} samples with period_ns {}", m.period_ns),
                ));
            }
            if m.period_ns
                .checked_mul(n as u64 - 1)
                .and_then(|d| d.checked_add(t0_ns))
                .is_none()
            {
                return Err(decode_err(
                    path,
                    topic,
                    sequence,
                    log_time,
                    "block's last sample time overflows u64 ns".into(),
                ));
            }
            Item::Block(AccelBlock {
                t0_ns,
                period_ns: m.period_ns,
                accel_mps2: m.accel_mps2,
                cross_y_mps2: m.cross_y_mps2,
                cross_z_mps2: m.cross_z_mps2,
                temperature_c: m.temperature_c,
                valid: m.valid,
            })
        }
        TopicKind::Encoder => {
            let m: EncoderMsg = match crate::fastjson::encoder(data) {
                Some(m) => m,
                None => parse(path, topic, sequence, log_time, data)?,
            };
            Item::Encoder(
                ts(m.timestamp)?,
                EncoderSample {
                    position_m: m.position_m,
                    count: m.count,
                    valid: m.valid,
                },
            )
        }
        TopicKind::Reference => {
            let m: ReferenceMsg = match crate::fastjson::reference(data) {
                Some(m) => m,
                None => parse(path, topic, sequence, log_time, data)?,
            };
            Item::Reference(
                ts(m.timestamp)?,
                ReferenceSample {
                    position_m: m.position_m,
                    valid: m.valid,
                },
            )
        }
        TopicKind::Truth => {
            let m: TruthMsg = parse(path, topic, sequence, log_time, data)?;
            Item::Truth(
                ts(m.timestamp)?,
                TruthSample {
                    position_m: m.position_m,
                    velocity_mps: m.velocity_mps,
                    accel_mps2: m.accel_mps2,
                },
            )
        }
        TopicKind::Estimate => {
            let m: EstimateIn = parse(path, topic, sequence, log_time, data)?;
            Item::Estimate(
                ts(m.timestamp)?,
                EstimateSample {
                    position_m: m.position_m,
                    velocity_mps: m.velocity_mps,
                    accel_bias_mps2: m.accel_bias_mps2,
                    sigma_position_m: m.sigma_position_m,
                    sigma_velocity_mps: m.sigma_velocity_mps,
                    innovation_m: m.innovation_m,
                    nis: m.nis,
                    flags: m.flags,
                },
            )
        }
        TopicKind::EstimateBlock => {
            let m: EstimateBlockIn = parse(path, topic, sequence, log_time, data)?;
            let t0_ns = ts(m.timestamp)?;
            let n = m.position_m.len();
            let consistent = [
                m.velocity_mps.len(),
                m.accel_bias_mps2.len(),
                m.sigma_position_m.len(),
                m.sigma_velocity_mps.len(),
                m.innovation_m.len(),
                m.nis.len(),
                m.flags.len(),
            ]
            .iter()
            .all(|&l| l == n);
            let err = |detail: String| decode_err(path, topic, sequence, log_time, detail);
            if !consistent {
                return Err(err("block arrays differ in length".into()));
            }
            if n == 0 || (n > 1 && m.period_ns == 0) {
                return Err(err(format!(
                    "block of {n} estimates with period_ns {}",
                    m.period_ns
                )));
            }
            if m.period_ns
                .checked_mul(n as u64 - 1)
                .and_then(|d| d.checked_add(t0_ns))
                .is_none()
            {
                return Err(err("block's last estimate time overflows u64 ns".into()));
            }
            let mut out = Vec::with_capacity(n);
            for (i, flags) in m.flags.into_iter().enumerate() {
                out.push((
                    t0_ns + m.period_ns * i as u64,
                    EstimateSample {
                        position_m: m.position_m[i],
                        velocity_mps: m.velocity_mps[i],
                        accel_bias_mps2: m.accel_bias_mps2[i],
                        sigma_position_m: m.sigma_position_m[i],
                        sigma_velocity_mps: m.sigma_velocity_mps[i],
                        innovation_m: m.innovation_m[i],
                        nis: m.nis[i],
                        flags,
                    },
                ));
            }
            Item::EstimateBlock(out)
        }
    })
}

impl Item {
    /// Time of the first and last sample.
    pub(super) fn span(&self) -> (u64, u64) {
        match self {
            Item::Accel(t, _)
            | Item::Encoder(t, _)
            | Item::Reference(t, _)
            | Item::Truth(t, _)
            | Item::Estimate(t, _) => (*t, *t),
            Item::Block(b) => (b.t0_ns, b.t_ns(b.len().saturating_sub(1))),
            Item::EstimateBlock(v) => (v.first().map_or(0, |e| e.0), v.last().map_or(0, |e| e.0)),
        }
    }
    /// Presence of the optional columns.
    pub(super) fn columns(&self) -> [bool; 3] {
        match self {
            Item::Accel(_, s) => [
                s.cross_y_mps2.is_some(),
                s.cross_z_mps2.is_some(),
                s.temperature_c.is_some(),
            ],
            Item::Block(b) => [
                b.cross_y_mps2.is_some(),
                b.cross_z_mps2.is_some(),
                b.temperature_c.is_some(),
            ],
            Item::Encoder(_, s) => [s.count.is_some(), false, false],
            _ => [false; 3],
        }
    }
}

#[derive(Default)]
pub(super) struct ChanCheck {
    last_ns: Option<u64>,
    columns: Option<[bool; 3]>,
}

/// Which topics of a strut had accelerometer samples / estimates: one-sample, block.
#[derive(Default, Clone, Copy)]
pub(super) struct Sources {
    samples: bool,
    blocks: bool,
}

#[derive(Default, Clone, Copy)]
pub(super) struct AccelSources {
    accel: Sources,
    estimate: Sources,
}

/// Decodes the strut topics of the wanted struts, checking time order, duplicates, optional
/// columns and accel ambiguity. Yields `(channel, item)`; decimated accel is skipped.
pub(crate) struct Decoder {
    pub raw: RawReader,
    opts: ReadOptions,
    filter: Option<String>,
    checks: HashMap<usize, ChanCheck>,
    accel_sources: HashMap<String, AccelSources>,
    buf: Vec<u8>,
    pub metadata: Vec<Metadata>,
}

impl Decoder {
    pub fn open(path: &Path, filter: Option<&str>, opts: &ReadOptions) -> Result<Decoder, IoError> {
        Ok(Decoder {
            raw: RawReader::open(path, opts)?,
            opts: opts.clone(),
            filter: filter.map(str::to_owned),
            checks: HashMap::new(),
            accel_sources: HashMap::new(),
            buf: Vec::with_capacity(1024),
            metadata: Vec::new(),
        })
    }

    pub fn next(&mut self) -> Option<Result<(Arc<ChannelInfo>, Item), IoError>> {
        loop {
            let raw = match self.raw.next(&mut self.buf)? {
                Ok(r) => r,
                Err(e) => return Some(Err(e)),
            };
            let (chan, sequence, log_time) = match raw {
                Raw::Metadata(m) => {
                    self.metadata.push(m);
                    continue;
                }
                Raw::Header { .. } => continue,
                Raw::Message {
                    chan,
                    sequence,
                    log_time,
                } => (chan, sequence, log_time),
            };
            let Some((strut, kind)) = &chan.role else {
                continue;
            };
            if chan.decimated || self.filter.as_ref().is_some_and(|f| f != strut) {
                continue;
            }
            let path = &self.raw.path;
            let item = match decode(path, *kind, &chan.topic, sequence, log_time, &self.buf) {
                Ok(i) => i,
                Err(e) => return Some(Err(e)),
            };
            if let Err(e) = self.check(&chan, sequence, &item) {
                return Some(Err(e));
            }
            return Some(Ok((chan, item)));
        }
    }

    pub(super) fn check(
        &mut self,
        chan: &Arc<ChannelInfo>,
        sequence: u32,
        item: &Item,
    ) -> Result<(), IoError> {
        let path = &self.raw.path;
        let (first, last) = item.span();
        let c = self.checks.entry(Arc::as_ptr(chan).addr()).or_default();
        if let Some(prev) = c.last_ns {
            if first < prev {
                return Err(IoError::TimeWentBack {
                    path: path.clone(),
                    topic: chan.topic.clone(),
                    sequence,
                    previous_ns: prev,
                    t_ns: first,
                });
            }
            if first == prev && self.opts.duplicates == DuplicatePolicy::Reject {
                return Err(IoError::DuplicateTime {
                    path: path.clone(),
                    topic: chan.topic.clone(),
                    sequence,
                    t_ns: first,
                });
            }
        }
        c.last_ns = Some(last);
        let cols = item.columns();
        match c.columns {
            None => c.columns = Some(cols),
            Some(prev) if prev != cols => {
                return Err(decode_err(
                    path,
                    &chan.topic,
                    sequence,
                    first,
                    "optional fields (cross_y_mps2, cross_z_mps2, temperature_c, count) must be present in every message of a topic or in none".into(),
                ));
            }
            Some(_) => {}
        }
        if let (Some((strut, _)), Item::Accel(..) | Item::Block(_)) = (&chan.role, item) {
            let src = &mut self.accel_sources.entry(strut.clone()).or_default().accel;
            if matches!(item, Item::Block(_)) {
                src.blocks = true;
            } else {
                src.samples = true;
            }
            if src.samples && src.blocks {
                return Err(IoError::AmbiguousAccel {
                    path: path.clone(),
                    strut: strut.clone(),
                });
            }
        }
        if let (Some((strut, _)), Item::Estimate(..) | Item::EstimateBlock(_)) = (&chan.role, item)
        {
            let src = &mut self
                .accel_sources
                .entry(strut.clone())
                .or_default()
                .estimate;
            if matches!(item, Item::EstimateBlock(_)) {
                src.blocks = true;
            } else {
                src.samples = true;
            }
            if src.samples && src.blocks {
                return Err(IoError::AmbiguousEstimate {
                    path: path.clone(),
                    strut: strut.clone(),
                });
            }
        }
        Ok(())
    }

    /// Strut names: the `strut_kf.struts` list of the run record first, then any other strut
    /// that has a channel, in file order.
    pub fn struts(&self) -> Vec<String> {
        struts_of(&self.metadata, &self.raw.seen)
    }

    pub(super) fn not_found(&self, strut: Option<&str>) -> IoError {
        not_found_in(&self.raw.path, &self.metadata, &self.raw.seen, strut)
    }

    /// The user metadata of `strut`: the run record's keys, then its strut record's keys.
    pub(super) fn strut_metadata(&self, strut: &str) -> Vec<(String, String)> {
        strut_metadata_of(&self.metadata, strut)
    }
}

pub(super) fn struts_of(metadata: &[Metadata], seen: &[Arc<ChannelInfo>]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for m in metadata {
        if m.name == schema::RUN_METADATA
            && let Some(list) = m.metadata.get(schema::KEY_STRUTS)
        {
            for s in list.split(',').filter(|s| !s.is_empty()) {
                if !out.iter().any(|o| o == s) {
                    out.push(s.to_owned());
                }
            }
        }
    }
    for c in seen {
        if let Some((s, _)) = &c.role
            && !out.contains(s)
        {
            out.push(s.clone());
        }
    }
    out
}

pub(super) fn not_found_in(
    path: &Path,
    metadata: &[Metadata],
    seen: &[Arc<ChannelInfo>],
    strut: Option<&str>,
) -> IoError {
    let available = struts_of(metadata, seen);
    if available.is_empty() {
        IoError::NoStrut {
            path: path.to_path_buf(),
            topics: seen
                .iter()
                .map(|c| format!("{} ({})", c.topic, c.schema_name))
                .collect(),
        }
    } else {
        IoError::StrutNotFound {
            path: path.to_path_buf(),
            strut: strut.unwrap_or_default().to_owned(),
            available,
        }
    }
}

pub(super) fn strut_metadata_of(metadata: &[Metadata], strut: &str) -> Vec<(String, String)> {
    let per = format!("{}{strut}", schema::STRUT_METADATA_PREFIX);
    let mut out = Vec::new();
    for m in metadata.iter().filter(|m| m.name == schema::RUN_METADATA) {
        out.extend(
            m.metadata
                .iter()
                .filter(|(k, _)| !k.starts_with(schema::RESERVED_KEY_PREFIX))
                .map(|(k, v)| (k.clone(), v.clone())),
        );
    }
    for m in metadata.iter().filter(|m| m.name == per) {
        out.extend(m.metadata.iter().map(|(k, v)| (k.clone(), v.clone())));
    }
    out
}
