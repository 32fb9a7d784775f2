//! `bag recover`: the readable part of a truncated or damaged bag (a SIGKILLed recording, a
//! flipped bit) written into a new, complete bag that every reader accepts.
//!
//! What is kept is what [`super::mcap_parse`] read before the first damage: the messages of every
//! complete chunk whose CRC matches (chunks are all or nothing), their schemas and channels as
//! recorded, and the attachments (CRC-checked) and metadata records before the damage. The new
//! bag is written by [`BagWriter`] like any recording: fresh chunks, message indexes, summary,
//! CRCs, footer and `metadata.yaml`.
//!
//! Metadata records carry no checksum of their own: in a file cut before its Data End record
//! nothing verifies them, so they are copied as found (the messages never are unverified).

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use super::BagError;
use super::mcap_parse::{Damage, parse};
use super::read::read_mcap_bytes;
use super::write::{BagWriter, CopiedChannel};

/// What `bag recover` wrote.
#[derive(Debug, Clone)]
pub struct Recovery {
    /// The new bag folder.
    pub dir: PathBuf,
    /// Its MCAP file.
    pub file: PathBuf,
    pub messages: usize,
    /// Complete chunks of the source whose messages were kept.
    pub chunks: usize,
    pub attachments: usize,
    pub metadata: usize,
    /// The source's damage (None: it was complete, and the new bag is a copy).
    pub damage: Option<Damage>,
}

/// The default output folder: `<bag folder>-recovered` beside the bag (for a bare `.mcap`, the
/// file's stem plus `-recovered`).
pub fn default_out_dir(bag: &Path, mcap_file: &Path) -> PathBuf {
    let base = if bag.is_dir() { bag.to_owned() } else { mcap_file.with_extension("") };
    let name = base.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "bag".into());
    base.with_file_name(format!("{name}-recovered"))
}

/// Writes the readable part of `bag` into `out` (default [`default_out_dir`]), which must not
/// exist or be an empty folder. Errors when the source holds nothing readable (no MCAP header)
/// or the new bag cannot be written; a partly written output folder is removed again.
pub fn recover(bag: &Path, out: Option<&Path>) -> Result<Recovery, BagError> {
    let (file, bytes) = read_mcap_bytes(bag)?;
    let parsed = parse(&bytes);
    if parsed.header.is_none() {
        let damage = parsed.damage.expect("a file without a header is damaged");
        return Err(BagError::Corrupt { path: file, damage });
    }
    let dir = out.map_or_else(|| default_out_dir(bag, &file), Path::to_owned);
    let unwritable = |detail: String| BagError::Unwritable { path: dir.clone(), detail };
    let created = if dir.exists() {
        let mut entries =
            fs::read_dir(&dir).map_err(|e| unwritable(format!("cannot read the folder: {e}")))?;
        if entries.next().is_some() {
            return Err(unwritable("the folder exists and is not empty (recover never overwrites)".into()));
        }
        false
    } else {
        fs::create_dir_all(&dir).map_err(|e| unwritable(format!("cannot create the folder: {e}")))?;
        true
    };
    let file_name = file
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "recovered_0.mcap".into());
    let result = write_recovered(&dir, &file_name, &parsed);
    if result.is_err() {
        if created {
            let _ = fs::remove_dir_all(&dir);
        } else {
            let _ = fs::remove_file(dir.join(&file_name));
            let _ = fs::remove_file(dir.join("metadata.yaml"));
        }
    }
    result?;
    Ok(Recovery {
        file: dir.join(&file_name),
        dir,
        messages: parsed.messages.len(),
        chunks: parsed.chunks,
        attachments: parsed.attachments.len(),
        metadata: parsed.metadata.len(),
        damage: parsed.damage,
    })
}

fn write_recovered(
    dir: &Path,
    file_name: &str,
    parsed: &super::mcap_parse::McapFile,
) -> Result<(), BagError> {
    // One writer topic per source channel, in channel-id order.
    let mut topic_of: BTreeMap<u16, usize> = BTreeMap::new();
    let mut channels = Vec::with_capacity(parsed.channels.len());
    for (id, channel) in &parsed.channels {
        let schema = parsed.schemas.get(&channel.schema_id);
        topic_of.insert(*id, channels.len());
        channels.push(CopiedChannel {
            topic: channel.topic.clone(),
            type_name: schema.map(|s| s.name.clone()).unwrap_or_default(),
            schema_encoding: schema.map(|s| s.encoding.clone()).unwrap_or_default(),
            schema: schema.map(|s| s.data.clone()).unwrap_or_default(),
            message_encoding: channel.message_encoding.clone(),
            metadata: channel.metadata.clone(),
        });
    }
    let mut writer = BagWriter::create_copy(dir, file_name, &channels)?;
    let metadata: Vec<(String, BTreeMap<String, String>)> =
        parsed.metadata.iter().map(|m| (m.name.clone(), m.metadata.clone())).collect();
    let attachments: Vec<mcap::Attachment<'_>> = parsed
        .attachments
        .iter()
        .map(|a| mcap::Attachment {
            log_time: a.log_time,
            create_time: a.create_time,
            name: a.name.clone(),
            media_type: a.media_type.clone(),
            data: Cow::Borrowed(&a.data),
        })
        .collect();
    writer.copy_records(&metadata, &attachments)?;
    for m in &parsed.messages {
        let topic = *topic_of.get(&m.channel_id).expect("the parser keeps messages of known channels only");
        writer.write(topic, m.log_time, m.publish_time, &m.data)?;
    }
    writer.finish()?;
    Ok(())
}
