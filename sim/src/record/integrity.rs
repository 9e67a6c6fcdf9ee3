//! Whether a recording's bytes are whole and unchanged, checked before a
//! report or a test trusts a figure drawn from them.
//!
//! Two passes. The first walks the top-level records by their length
//! fields, so a truncated file says where it ends and which record it cuts.
//! The second reads the file with every CRC the MCAP format has checked:
//! each chunk's, the attachments', the data section's (every byte from the
//! start to the Data End record) and the summary section's (every byte
//! from the summary to the footer's CRC field). Together they cover every
//! byte of a file the writer closed, so a single flipped bit anywhere is
//! found; the messages name the record and its byte offset.

use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;

const MAGIC: &[u8] = mcap::MAGIC;
/// Opcode (1 byte) and record length (8 bytes).
const RECORD_HEAD_LEN: usize = 9;
/// The largest record, or decompressed chunk, a recording may have: the
/// recorder's chunks are a few MB.
const MAX_RECORD_BYTES: usize = 1 << 30;
const OP_FOOTER: u8 = 0x02;
const OP_CHUNK: u8 = 0x06;
const OP_ATTACHMENT: u8 = 0x09;
const OP_DATA_END: u8 = 0x0f;

/// One top-level record: its opcode and where it starts [byte].
#[derive(Debug, Clone, Copy)]
struct RecordAt {
    op: u8,
    offset: usize,
}

/// What is wrong with `bytes` as a closed MCAP file, in words that say
/// where; `Ok` when every record is whole and every CRC matches.
pub fn check(bytes: &[u8]) -> Result<(), String> {
    let records = walk(bytes)?;
    verify_crcs(bytes, &records)
}

fn record_name(op: u8) -> &'static str {
    match op {
        0x01 => "Header",
        0x02 => "Footer",
        0x03 => "Schema",
        0x04 => "Channel",
        0x05 => "Message",
        0x06 => "Chunk",
        0x07 => "Message Index",
        0x08 => "Chunk Index",
        0x09 => "Attachment",
        0x0a => "Attachment Index",
        0x0b => "Statistics",
        0x0c => "Metadata",
        0x0d => "Metadata Index",
        0x0e => "Summary Offset",
        0x0f => "Data End",
        0x80.. => "private",
        _ => "unknown",
    }
}

/// The top-level records from the header to the footer, checking that
/// each fits in the file and that the end magic follows the footer.
fn walk(bytes: &[u8]) -> Result<Vec<RecordAt>, String> {
    let n = bytes.len();
    if n < MAGIC.len() {
        return Err(if MAGIC.starts_with(bytes) {
            format!("truncated: {n} bytes, not even the MCAP magic")
        } else {
            "not an MCAP file: no MCAP magic at byte 0".into()
        });
    }
    if !bytes.starts_with(MAGIC) {
        return Err("not an MCAP file: no MCAP magic at byte 0".into());
    }
    let mut records = Vec::new();
    let mut at = MAGIC.len();
    while at < n {
        if n - at < RECORD_HEAD_LEN {
            return Err(format!(
                "truncated: the record at byte {at} is cut off in its header (the file ends at byte {n}){}",
                after(&records)
            ));
        }
        let op = bytes[at];
        let len = u64::from_le_bytes(bytes[at + 1..at + RECORD_HEAD_LEN].try_into().unwrap());
        let end = (at + RECORD_HEAD_LEN).saturating_add(usize::try_from(len).unwrap_or(usize::MAX));
        if end > n {
            return Err(format!(
                "truncated or corrupt: the {} record at byte {at} is {len} bytes long, past the end of the file at byte {n}",
                record_name(op)
            ));
        }
        records.push(RecordAt { op, offset: at });
        if op == OP_FOOTER {
            return end_magic(bytes, end).map(|()| records);
        }
        at = end;
    }
    Err(format!(
        "truncated: no footer (the file ends at byte {n}){}",
        after(&records)
    ))
}

fn after(records: &[RecordAt]) -> String {
    records.last().map_or(String::new(), |r| {
        format!(
            " after the {} record at byte {}",
            record_name(r.op),
            r.offset
        )
    })
}

fn end_magic(bytes: &[u8], footer_end: usize) -> Result<(), String> {
    let rest = &bytes[footer_end..];
    if rest.len() < MAGIC.len() {
        return Err(format!(
            "truncated: the end magic after the footer is missing (the file ends at byte {})",
            bytes.len()
        ));
    }
    if &rest[..MAGIC.len()] != MAGIC {
        return Err(format!("corrupt: no MCAP end magic at byte {footer_end}"));
    }
    if rest.len() > MAGIC.len() {
        return Err(format!(
            "corrupt: {} bytes after the end magic at byte {footer_end}",
            rest.len() - MAGIC.len()
        ));
    }
    Ok(())
}

/// Reads the whole file with every CRC checked, naming the record a
/// mismatch is in from the walk's offsets.
fn verify_crcs(bytes: &[u8], records: &[RecordAt]) -> Result<(), String> {
    let options = LinearReaderOptions::default()
        .with_prevalidate_chunk_crcs(true)
        .with_validate_data_section_crc(true)
        .with_validate_summary_section_crc(true)
        .with_check_finishes_after_end_magic(true)
        // A flipped bit in a chunk's uncompressed size would otherwise ask
        // for terabytes before the data section's CRC is reached.
        .with_record_length_limit(MAX_RECORD_BYTES);
    let mut reader = LinearReader::new_with_options(options);
    let mut fed = 0usize;
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let k = need.min(bytes.len() - fed);
                reader.insert(k).copy_from_slice(&bytes[fed..fed + k]);
                reader.notify_read(k);
                fed += k;
            }
            Ok(LinearReadEvent::Record { opcode, data }) if opcode == OP_ATTACHMENT => {
                attachment(data).map_err(|e| {
                    let b = last_before(records, Some(OP_ATTACHMENT), fed).unwrap_or(0);
                    format!("corrupt: the attachment at byte {b}: {e}")
                })?;
            }
            Ok(LinearReadEvent::Record { opcode, data }) => {
                mcap::parse_record(opcode, data).map_err(|e| describe(&e, records, fed))?;
            }
            Err(e) => return Err(describe(&e, records, fed)),
        }
    }
    Ok(())
}

/// Checks an Attachment record's layout and CRC here: `mcap::parse_record`
/// panics on an attachment shorter than its own fields (mcap 0.26).
fn attachment(body: &[u8]) -> Result<(), String> {
    fn take<'a>(b: &mut &'a [u8], n: usize) -> Result<&'a [u8], String> {
        if b.len() < n {
            return Err("its fields run past its end".into());
        }
        let (head, rest) = b.split_at(n);
        *b = rest;
        Ok(head)
    }
    fn len_prefixed(b: &mut &[u8]) -> Result<(), String> {
        let n = u32::from_le_bytes(take(b, 4)?.try_into().unwrap());
        take(b, n as usize).map(|_| ())
    }
    let mut rest = body;
    take(&mut rest, 16)?; // log and create time
    len_prefixed(&mut rest)?; // name
    len_prefixed(&mut rest)?; // media type
    let data_len = u64::from_le_bytes(take(&mut rest, 8)?.try_into().unwrap());
    take(&mut rest, usize::try_from(data_len).unwrap_or(usize::MAX))?;
    let covered = body.len() - rest.len();
    let saved = u32::from_le_bytes(
        take(&mut rest, 4)?
            .try_into()
            .expect("take returns 4 bytes"),
    );
    let calculated = crc32fast::hash(&body[..covered]);
    if saved != 0 && saved != calculated {
        return Err(format!(
            "CRC mismatch: stored {saved:08x}, computed {calculated:08x}"
        ));
    }
    Ok(())
}

/// The last top-level record of kind `op` that starts before byte `fed`
/// (what the reader had read when it failed).
fn last_before(records: &[RecordAt], op: Option<u8>, fed: usize) -> Option<usize> {
    records
        .iter()
        .rev()
        .find(|r| r.offset < fed && op.is_none_or(|op| r.op == op))
        .map(|r| r.offset)
}

fn describe(e: &McapError, records: &[RecordAt], fed: usize) -> String {
    let at =
        |op| last_before(records, Some(op), fed).map_or(String::new(), |b| format!(" at byte {b}"));
    match e {
        McapError::BadChunkCrc { saved, calculated } => format!(
            "CRC mismatch in the chunk{}: stored {saved:08x}, computed {calculated:08x}",
            at(OP_CHUNK)
        ),
        McapError::ChunkTooLarge(len) | McapError::RecordTooLarge { len, .. } => format!(
            "corrupt: a record{} claims {len} bytes, more than any recording holds",
            at(OP_CHUNK)
        ),
        McapError::DecompressionError(m) => {
            format!("corrupt: the chunk{} does not decompress: {m}", at(OP_CHUNK))
        }
        McapError::BadDataCrc { saved, calculated } => format!(
            "CRC mismatch in the data section (bytes 0 to the Data End record{}): stored {saved:08x}, computed {calculated:08x}",
            at(OP_DATA_END)
        ),
        McapError::BadSummaryCrc { saved, calculated } => format!(
            "CRC mismatch in the summary section (after the Data End record{}): stored {saved:08x}, computed {calculated:08x}",
            at(OP_DATA_END)
        ),
        other => {
            let near = last_before(records, None, fed).map_or(String::new(), |b| {
                let op = records.iter().find(|r| r.offset == b).map_or(0, |r| r.op);
                format!(" in or after the {} record at byte {b}", record_name(op))
            });
            format!("corrupt{near}: {other}")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    /// A small closed MCAP with chunks, a schema and an attachment.
    fn sample() -> Vec<u8> {
        sample_compressed(Some(mcap::Compression::Zstd))
    }

    fn sample_compressed(compression: Option<mcap::Compression>) -> Vec<u8> {
        let mut w = mcap::WriteOptions::new()
            .compression(compression)
            .chunk_size(Some(256))
            .create(Cursor::new(Vec::new()))
            .unwrap();
        let schema = w.add_schema("s", "jsonschema", b"{}").unwrap();
        let ch = w
            .add_channel(schema, "/t", "json", &Default::default())
            .unwrap();
        for k in 0..50u64 {
            let header = mcap::records::MessageHeader {
                channel_id: ch,
                sequence: k as u32,
                log_time: k,
                publish_time: k,
            };
            w.write_to_known_channel(&header, format!("{{\"k\":{k}}}").as_bytes())
                .unwrap();
        }
        w.attach(&mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: "a".into(),
            media_type: "text/plain".into(),
            data: std::borrow::Cow::Borrowed(b"attached"),
        })
        .unwrap();
        w.finish().unwrap();
        w.into_inner().into_inner()
    }

    #[test]
    fn a_whole_file_passes() {
        check(&sample()).unwrap();
    }

    #[test]
    fn every_flipped_bit_and_every_cut_is_found() {
        for good in [sample(), sample_compressed(None)] {
            every_flip_and_cut(&good);
        }
    }

    fn every_flip_and_cut(good: &[u8]) {
        for at in 0..good.len() {
            for bit in [0u8, 7] {
                let mut bad = good.to_vec();
                bad[at] ^= 1 << bit;
                assert!(
                    check(&bad).is_err(),
                    "bit {bit} of byte {at} of {}",
                    good.len()
                );
            }
            let e = check(&good[..at]).unwrap_err();
            assert!(
                e.starts_with("truncated") || e.starts_with("not an MCAP"),
                "cut at {at}: {e}"
            );
        }
    }

    #[test]
    fn a_chunk_mismatch_names_the_chunk() {
        let good = sample_compressed(None);
        let records = walk(&good).unwrap();
        let chunk = records.iter().find(|r| r.op == OP_CHUNK).unwrap().offset;
        let mut bad = good.clone();
        let last_byte_of_chunk = records.iter().find(|r| r.offset > chunk).unwrap().offset - 1;
        bad[last_byte_of_chunk] ^= 0x10;
        let e = check(&bad).unwrap_err();
        assert!(
            e.starts_with(&format!("CRC mismatch in the chunk at byte {chunk}:")),
            "{e}"
        );
    }

    #[test]
    fn trailing_bytes_and_other_files_are_refused() {
        let mut long = sample();
        long.extend_from_slice(b"xx");
        assert!(check(&long)
            .unwrap_err()
            .contains("2 bytes after the end magic"));
        assert_eq!(
            check(b"PK\x03\x04 a zip, not a recording").unwrap_err(),
            "not an MCAP file: no MCAP magic at byte 0"
        );
        assert!(check(b"").unwrap_err().starts_with("truncated: 0 bytes"));
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(300))]
        /// Garbage after the magic, or spliced into a real file, is an
        /// error, never a panic or a huge allocation.
        #[test]
        fn garbage_is_an_error(
            tail in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..3000),
            at in 0usize..4000,
        ) {
            let mut b = MAGIC.to_vec();
            b.extend_from_slice(&tail);
            proptest::prop_assert!(check(&b).is_err());
            let mut spliced = sample();
            let at = at.min(spliced.len());
            spliced.splice(at..(at + tail.len()).min(spliced.len()), tail.iter().copied());
            if spliced != sample() {
                proptest::prop_assert!(check(&spliced).is_err());
            }
        }
    }
}
