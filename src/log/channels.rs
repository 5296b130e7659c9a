//! Registering the log's channels: each schema (self-contained,
//! [`inline_schema_for`](super::schema::inline_schema_for)) and channel in the MCAP file,
//! remembered so that the live view advertises exactly the file's list.

use std::io::BufWriter;
use std::path::Path;

use super::error::LogError;
use super::live::{LiveFeed, LiveServer};
use super::mcap_file::McapFile;
use super::messages::TopicMessage;
use super::sink::LogFile;

/// The MCAP writer while channels are registered, with the list of what was registered (the
/// live view advertises exactly that list).
pub(super) struct Registry {
    pub(super) mcap: McapFile<BufWriter<LogFile>>,
    /// (channel id, topic, schema name, schema bytes).
    pub(super) registered: Vec<(u16, &'static str, &'static str, Vec<u8>)>,
}

impl std::ops::Deref for Registry {
    type Target = McapFile<BufWriter<LogFile>>;
    fn deref(&self) -> &Self::Target {
        &self.mcap
    }
}

impl std::ops::DerefMut for Registry {
    fn deref_mut(&mut self) -> &mut Self::Target {
        &mut self.mcap
    }
}

/// Registers `T`'s schema (self-contained: [`inline_schema_for`](super::schema::inline_schema_for))
/// and channel.
pub(super) fn register<T: TopicMessage>(
    registry: &mut Registry,
    path: &Path,
) -> Result<u16, LogError> {
    let mcap_err = |e| LogError::Mcap {
        path: path.to_owned(),
        source: mcap::McapError::Io(e),
    };
    let schema = super::schema::inline_schema_for::<T>();
    let data = serde_json::to_vec(&schema).map_err(|source| LogError::Encode {
        path: path.to_owned(),
        topic: T::TOPIC,
        source,
    })?;
    let schema_id = registry
        .add_schema(T::SCHEMA_NAME, "jsonschema", &data)
        .map_err(mcap_err)?;
    let channel_id = registry
        .add_channel(schema_id, T::TOPIC, "json")
        .map_err(mcap_err)?;
    registry
        .registered
        .push((channel_id, T::TOPIC, T::SCHEMA_NAME, data));
    Ok(channel_id)
}

/// Advertises on the live view every channel registered in the file, by topic index.
pub(super) fn advertise(
    live: &LiveServer,
    registry: &Registry,
    channels: &[Option<u16>],
    path: &Path,
) -> Result<LiveFeed, LogError> {
    let mut feed = live.feed();
    for (index, id) in channels.iter().enumerate() {
        let Some(id) = id else { continue };
        if let Some((_, topic, schema_name, data)) = registry.registered.iter().find(|r| r.0 == *id)
        {
            feed.add_channel(index, topic, schema_name, data)
                .map_err(|source| LogError::Live {
                    path: path.to_owned(),
                    source,
                })?;
        }
    }
    Ok(feed)
}
