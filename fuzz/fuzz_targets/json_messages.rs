//! The JSON message decoder behind a valid MCAP container.
//!
//! strut-io does not expose its per-message decoder, so this target builds a well-formed MCAP
//! file (right schemas, channels, CRCs) whose message payloads are the fuzzer's bytes, and reads
//! it with every reader entry point. Input: segments separated by `0xFF` (a byte that never
//! occurs in UTF-8); a segment is `[selector][json…]`. The selector picks the topic kind
//! (`% TopicKind::ALL.len()`, in that order), the strut (`0x80`: `leg1`), the decimated role on
//! `/S/accel` and `/S/estimate` (`0x40`), and whether `log_time` follows the message's own `"timestamp"`
//! (default) or a counter (`0x20`, mostly a mismatch the reader must reject).
#![no_main]

use std::collections::BTreeMap;
use std::io::Cursor;

use libfuzzer_sys::fuzz_target;
use strut_io::TopicKind;
use strut_io::schema::{CHANNEL_ROLE_KEY, MESSAGE_ENCODING, ROLE_DECIMATED, SCHEMA_ENCODING};

fn stamp_of(json: &[u8]) -> Option<u64> {
    let v: serde_json::Value = serde_json::from_slice(json).ok()?;
    let ts = v.get("timestamp")?;
    let sec = ts.get("sec")?.as_u64()?;
    let nsec = ts.get("nsec")?.as_u64()?;
    sec.checked_mul(1_000_000_000)?.checked_add(nsec)
}

fn build(data: &[u8]) -> Option<Vec<u8>> {
    let mut w = mcap::WriteOptions::new()
        .profile("")
        .create(Cursor::new(Vec::new()))
        .ok()?;
    let mut channels: BTreeMap<(u8, bool, bool), (u16, u32)> = BTreeMap::new();
    let mut counter = 0u64;
    for seg in data.split(|&b| b == 0xFF).take(512) {
        let Some((&sel, json)) = seg.split_first() else {
            continue;
        };
        let ki = sel % TopicKind::ALL.len() as u8;
        let kind = TopicKind::ALL[usize::from(ki)];
        let leg = sel & 0x80 != 0;
        let decimated =
            sel & 0x40 != 0 && matches!(kind, TopicKind::Accel | TopicKind::Estimate);
        let key = (ki, leg, decimated);
        let id = if let Some((id, _)) = channels.get(&key) {
            *id
        } else {
            let schema = w
                .add_schema(
                    kind.schema_name(),
                    SCHEMA_ENCODING,
                    kind.schema().as_bytes(),
                )
                .ok()?;
            let mut meta = BTreeMap::new();
            if decimated {
                meta.insert(CHANNEL_ROLE_KEY.to_owned(), ROLE_DECIMATED.to_owned());
            }
            let topic = kind.topic(if leg { "leg1" } else { "strut" });
            let id = w
                .add_channel(schema, &topic, MESSAGE_ENCODING, &meta)
                .ok()?;
            channels.insert(key, (id, 0));
            id
        };
        counter += 1_000_000;
        let t = if sel & 0x20 != 0 {
            counter
        } else {
            stamp_of(json).unwrap_or(counter)
        };
        let seq = channels.get_mut(&key).map_or(0, |c| {
            c.1 += 1;
            c.1 - 1
        });
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: seq,
            log_time: t,
            publish_time: t,
        };
        w.write_to_known_channel(&header, json).ok()?;
    }
    w.finish().ok()?;
    Some(w.into_inner().into_inner())
}

fuzz_target!(|data: &[u8]| {
    // The public serde form of the estimate message.
    for seg in data.split(|&b| b == 0xFF) {
        let _ = serde_json::from_slice::<strut_io::EstimateSample>(seg);
    }
    if let Some(bytes) = build(data) {
        let path = strut_fuzz::write_scratch("json", &bytes);
        strut_fuzz::exercise_file(&path, true);
    }
});
