//! A check of an MCAP file's declared lengths before the `mcap` crate reads it. mcap 0.26
//! reserves the length a string field declares before it looks at how many bytes there are,
//! so four bytes in a crafted file make it allocate up to 4 GiB (found by the `recording` fuzz
//! target: `fuzz/regressions/recording/`). Here every length prefix of every record (MCAP
//! spec, records 0x01–0x0F) must fit in its record, chunks are checked record by record, and
//! the offsets the footer and the metadata indexes point to must be records of the file.

use std::collections::BTreeSet;

/// Why the file cannot be read safely.
pub type Bad = String;

struct Body<'a> {
    b: &'a [u8],
    what: &'static str,
}

impl<'a> Body<'a> {
    fn take(&mut self, n: u64) -> Result<&'a [u8], Bad> {
        if n > self.b.len() as u64 {
            return Err(format!(
                "a {} record declares {n} bytes where {} remain",
                self.what,
                self.b.len()
            ));
        }
        let (head, rest) = self.b.split_at(n as usize);
        self.b = rest;
        Ok(head)
    }
    fn u32(&mut self) -> Result<u32, Bad> {
        let s = self.take(4)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }
    fn u64(&mut self) -> Result<u64, Bad> {
        let s = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(s);
        Ok(u64::from_le_bytes(a))
    }
    /// A u32-length string, byte array or map.
    fn prefixed(&mut self) -> Result<&'a [u8], Bad> {
        let n = self.u32()?;
        self.take(n as u64)
    }
    /// A map of strings to strings: its byte length, then pairs of prefixed strings.
    fn string_map(&mut self) -> Result<(), Bad> {
        let mut m = Body {
            b: self.prefixed()?,
            what: self.what,
        };
        while !m.b.is_empty() {
            m.prefixed()?;
            m.prefixed()?;
        }
        Ok(())
    }
}

/// Checks one record body of `opcode`; the records of an uncompressed chunk in turn.
fn record(opcode: u8, body: &[u8], depth: u32) -> Result<(), Bad> {
    let what = match opcode {
        0x01 => "header",
        0x03 => "schema",
        0x04 => "channel",
        0x06 => "chunk",
        0x07 => "message index",
        0x08 => "chunk index",
        0x09 => "attachment",
        0x0A => "attachment index",
        0x0B => "statistics",
        0x0C => "metadata",
        0x0D => "metadata index",
        _ => "other",
    };
    let mut r = Body { b: body, what };
    match opcode {
        0x01 => {
            r.prefixed()?;
            r.prefixed()?;
        }
        0x03 => {
            r.take(2)?;
            r.prefixed()?;
            r.prefixed()?;
            r.prefixed()?;
        }
        0x04 => {
            r.take(4)?;
            r.prefixed()?;
            r.prefixed()?;
            r.string_map()?;
        }
        0x06 => {
            r.take(16)?;
            let uncompressed = r.u64()?;
            r.take(4)?;
            let compression = r.prefixed()?;
            let n = r.u64()?;
            let records = r.take(n)?;
            if !compression.is_empty() {
                return Err("a chunk is compressed; this build reads the uncompressed recordings fofpidctl writes".into());
            }
            if uncompressed != n {
                return Err(format!(
                    "an uncompressed chunk declares {uncompressed} bytes and holds {n}"
                ));
            }
            if depth > 0 {
                return Err("a chunk inside a chunk".into());
            }
            records_of(records, depth + 1, &mut BTreeSet::new())?;
        }
        0x07 => {
            r.take(2)?;
            r.prefixed()?;
        }
        0x08 => {
            r.take(32)?;
            r.prefixed()?;
            r.take(8)?;
            r.prefixed()?;
        }
        0x09 => {
            r.take(16)?;
            r.prefixed()?;
            r.prefixed()?;
            let n = r.u64()?;
            r.take(n)?;
        }
        0x0A => {
            r.take(40)?;
            r.prefixed()?;
            r.prefixed()?;
        }
        0x0B => {
            r.take(42)?;
            r.prefixed()?;
        }
        0x0C => {
            r.prefixed()?;
            r.string_map()?;
        }
        0x0D => {
            r.take(16)?;
            r.prefixed()?;
        }
        // Footer, message, summary offset, data end and unknown records: fixed fields or
        // opaque data, nothing that declares a length.
        _ => {}
    }
    Ok(())
}

/// Walks a sequence of records (opcode, u64 length, body), collecting their offsets.
fn records_of(mut b: &[u8], depth: u32, offsets: &mut BTreeSet<(usize, u8)>) -> Result<(), Bad> {
    let start = b.as_ptr() as usize;
    while !b.is_empty() {
        if b.len() < 9 {
            return Err("the file ends inside a record's opcode and length".into());
        }
        let opcode = b[0];
        let mut len = [0u8; 8];
        len.copy_from_slice(&b[1..9]);
        let len = u64::from_le_bytes(len);
        if len > (b.len() - 9) as u64 {
            return Err(format!(
                "a record (opcode {opcode:#04x}) declares {len} bytes where {} remain",
                b.len() - 9
            ));
        }
        offsets.insert((b.as_ptr() as usize - start, opcode));
        let body = &b[9..9 + len as usize];
        record(opcode, body, depth)?;
        b = &b[9 + len as usize..];
    }
    Ok(())
}

/// Checks `buf` as an MCAP file; `Ok` when every declared length fits.
pub fn check(buf: &[u8]) -> Result<(), Bad> {
    let magic = mcap::MAGIC;
    let m = magic.len();
    if buf.len() < 2 * m || &buf[..m] != magic || &buf[buf.len() - m..] != magic {
        return Err("not an MCAP file (no magic at both ends)".into());
    }
    let inner = &buf[m..buf.len() - m];
    let mut offsets = BTreeSet::new();
    records_of(inner, 0, &mut offsets)?;
    // Offsets from the start of the file that the footer and metadata indexes point to.
    let at = |off: u64, opcode: Option<u8>| {
        off == 0
            || (off as usize).checked_sub(m).is_some_and(|o| {
                offsets
                    .iter()
                    .any(|&(x, c)| x == o && opcode.is_none_or(|k| k == c))
            })
    };
    let Some(&(footer, 0x02)) = offsets.iter().next_back() else {
        return Err("the last record is not a footer".into());
    };
    let f = &inner[footer + 9..];
    let mut fb = Body {
        b: f,
        what: "footer",
    };
    let (summary_start, summary_offsets) = (fb.u64()?, fb.u64()?);
    if !at(summary_start, None) || !at(summary_offsets, None) {
        return Err("the footer points into the middle of a record".into());
    }
    for &(o, opcode) in &offsets {
        if opcode == 0x0D {
            let mut r = Body {
                b: &inner[o + 9..],
                what: "metadata index",
            };
            let off = r.u64()?;
            if !at(off, Some(0x0C)) {
                return Err("a metadata index points at no metadata record".into());
            }
        }
    }
    Ok(())
}
