//! JSON channels beside the strut topics (the hexapod's Foxglove topics, `docs/mcap-schema.md`):
//! the strut readers ignore them.

use std::collections::BTreeMap;

use super::writer::{RunWriter, mcap_err};
use crate::error::IoError;
use crate::schema;

/// A JSON channel added with [`RunWriter::add_json_channel`]: its id and message count.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JsonChannel {
    id: u16,
    topic: String,
    sequence: u32,
    last_ns: Option<u64>,
}

impl RunWriter {
    /// Adds a channel `topic` with a `jsonschema` schema named `schema_name` (`schema_json`
    /// its text) outside the strut topics. A topic of the strut layout (`/S/accel`, …) is
    /// refused.
    ///
    /// # Errors
    /// [`IoError::InvalidInput`] after [`RunWriter::finish`], for a strut topic or when the
    /// channels run out; the MCAP writer's errors.
    pub fn add_json_channel(
        &mut self,
        topic: &str,
        schema_name: &'static str,
        schema_json: &'static str,
    ) -> Result<JsonChannel, IoError> {
        self.check_open("add_json_channel")?;
        if schema::parse_topic(topic).is_some() {
            return Err(self.invalid(format!("{topic} is a strut topic")));
        }
        let path = self.path.clone();
        let id = self.n_schemas + 1;
        self.mcap()?
            .add_schema(id, schema_name, schema::SCHEMA_ENCODING, schema_json)
            .map_err(|e| mcap_err(&path, e))?;
        self.n_schemas = id;
        let ch = self.n_channels;
        if ch == u16::MAX {
            return Err(self.invalid("too many channels".into()));
        }
        self.mcap()?
            .add_channel(ch, id, topic, schema::MESSAGE_ENCODING, BTreeMap::new())
            .map_err(|e| mcap_err(&path, e))?;
        self.n_channels = ch + 1;
        Ok(JsonChannel {
            id: ch,
            topic: topic.to_owned(),
            sequence: 0,
            last_ns: None,
        })
    }

    /// Writes `value` as JSON on `channel` at `log_ns` (also its publish time).
    ///
    /// # Errors
    /// [`IoError::InvalidInput`] when time goes backwards on the channel or the value cannot
    /// be encoded; the MCAP writer's errors.
    pub fn write_json<T: serde::Serialize>(
        &mut self,
        channel: &mut JsonChannel,
        log_ns: u64,
        value: &T,
    ) -> Result<(), IoError> {
        if channel.last_ns.is_some_and(|t| log_ns < t) {
            return Err(self.invalid(format!(
                "topic {}: time went backwards to {log_ns} ns",
                channel.topic
            )));
        }
        self.start()?;
        self.encode(value)?;
        let header = mcap::records::MessageHeader {
            channel_id: channel.id,
            sequence: channel.sequence,
            log_time: log_ns,
            publish_time: log_ns,
        };
        channel.sequence = channel.sequence.wrapping_add(1);
        channel.last_ns = Some(log_ns);
        self.stats.messages += 1;
        let path = self.path.clone();
        let buf = std::mem::take(&mut self.buf);
        let r = self
            .mcap()?
            .write_message(&header, &buf)
            .map_err(|e| mcap_err(&path, e));
        self.buf = buf;
        r
    }
}
