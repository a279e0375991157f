//! A finished grid's rows, read back by the frontier that follows it
//! ([`super::frontier`]): a frontier candidate that is one of the grid's
//! designs takes the grid's answer (status, gamma, feasibility, binding
//! pairs, the reduced controller's cells, the margins) instead of solving
//! its LP, its reduction and its margins again. No design LP is solved
//! twice in a run (as no m* LP is: [`super::limits::LimitTable`]), and
//! frontier.csv agrees with designs.csv, bit for bit, on every design the
//! two share.
//!
//! The rows are trusted only when designs.csv is whole and is the file
//! its run.json describes: its header is the grid's, it has every design
//! of the grid in design order, and its content hash is the manifest's
//! `designs_hash`. Anything else (a shard, an unfinished or edited file)
//! is not read, and the frontier solves its candidates itself. Because
//! designs.csv is byte-identical across thread counts, resumes and merged
//! shards, so is a frontier that reads it.
//!
//! Memory stays flat in the grid's size: one file offset per
//! [`ROW_BLOCK`] rows; a row is read from the file when asked for.

use std::fs::File;
use std::io::{BufRead, BufReader, Seek, SeekFrom};
use std::path::Path;
use std::sync::Mutex;

use crate::records::designs::{DesignRow, DesignSchema};
use crate::records::manifest::Fnv64;

/// Rows per kept file offset: a row is found by a seek and at most
/// ROW_BLOCK line reads; 10^7 designs keep 5 MB of offsets.
pub const ROW_BLOCK: u64 = 16;

/// The rows of a whole designs.csv, read on demand.
#[derive(Debug)]
pub struct GridRows {
    file: Mutex<BufReader<File>>,
    /// Byte offset of row `ROW_BLOCK * b` at index b.
    blocks: Vec<u64>,
    schema: DesignSchema,
    count: u64,
}

impl GridRows {
    /// The rows of the designs.csv at `path` when it is whole: the header
    /// `schema` writes, rows `0..count` in order, one per line, nothing
    /// after them, and content hash `hash` (`fnv1a64:...`, run.json's
    /// `designs_hash`). None otherwise (including any I/O error): the
    /// caller then solves what it needs.
    pub fn open(path: &Path, hash: &str, schema: &DesignSchema, count: u64) -> Option<Self> {
        let mut reader = BufReader::new(File::open(path).ok()?);
        let mut h = Fnv64::default();
        let mut line = Vec::new();
        reader.read_until(b'\n', &mut line).ok()?;
        if line != schema.header_line() {
            return None;
        }
        h.update(&line);
        let mut offset = line.len() as u64;
        let mut blocks = Vec::with_capacity(count.div_ceil(ROW_BLOCK) as usize);
        for id in 0..count {
            line.clear();
            let n = reader.read_until(b'\n', &mut line).ok()?;
            if n == 0 || line.last() != Some(&b'\n') {
                return None;
            }
            let first = line.split(|b| *b == b',').next()?;
            if first != id.to_string().as_bytes() {
                return None;
            }
            if id.is_multiple_of(ROW_BLOCK) {
                blocks.push(offset);
            }
            h.update(&line);
            offset += n as u64;
        }
        line.clear();
        if reader.read_until(b'\n', &mut line).ok()? != 0 || h.hex() != hash {
            return None;
        }
        Some(Self {
            file: Mutex::new(reader),
            blocks,
            schema: schema.clone(),
            count,
        })
    }

    /// Design `id`'s row, or None (beyond the grid, or unreadable now).
    pub fn row(&self, id: u64) -> Option<DesignRow> {
        if id >= self.count {
            return None;
        }
        let mut reader = self.file.lock().ok()?;
        let start = *self.blocks.get((id / ROW_BLOCK) as usize)?;
        reader.seek(SeekFrom::Start(start)).ok()?;
        let mut line = String::new();
        for _ in 0..=id % ROW_BLOCK {
            line.clear();
            reader.read_line(&mut line).ok()?;
        }
        drop(reader);
        let row = self.schema.parse_line(line.strip_suffix('\n')?)?;
        (row.design_id == id).then_some(row)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::lp::SolveStatus;
    use crate::records::designs::{MarginCells, Reduced};
    use crate::records::manifest::content_hash;

    fn row(id: u64) -> DesignRow {
        DesignRow {
            design_id: id,
            axis_values: vec![format!("0.{id}")],
            status: if id.is_multiple_of(3) {
                SolveStatus::Infeasible
            } else {
                SolveStatus::Solved
            },
            gamma: (!id.is_multiple_of(3)).then(|| 1.0 / (id as f64 + 0.7)),
            feasible: id.is_multiple_of(2),
            tail_ok: Some(true),
            binding: if id.is_multiple_of(5) {
                "d->u;n->y".into()
            } else {
                String::new()
            },
            controller_order: Some(4),
            gamma_limit: Some(0.1 * id as f64),
            reduced: Reduced::default(),
            margins: MarginCells::default(),
            then: None,
        }
    }

    /// A designs.csv of `n` rows in a temporary directory.
    fn written(n: u64) -> (tempfile::TempDir, std::path::PathBuf, DesignSchema, Vec<u8>) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("designs.csv");
        let schema = DesignSchema::for_axes(&["settle_time".to_string()], false);
        let mut bytes = schema.header_line();
        for id in 0..n {
            bytes.extend(row(id).to_line());
        }
        std::fs::write(&path, &bytes).unwrap();
        (dir, path, schema, bytes)
    }

    #[test]
    fn every_row_reads_back_as_written_in_any_order() {
        // 37 rows: blocks of 16, the last one partial
        let (_d, path, schema, bytes) = written(37);
        let rows = GridRows::open(&path, &content_hash(&bytes), &schema, 37).unwrap();
        for id in (0..37).rev().chain([16, 0, 31, 32]) {
            assert_eq!(rows.row(id), Some(row(id)), "row {id}");
        }
        assert_eq!(rows.row(37), None);
    }

    #[test]
    fn a_file_that_is_not_the_manifests_is_not_read() {
        let (_d, path, schema, bytes) = written(20);
        let hash = content_hash(&bytes);
        // another hash, another count, another header
        assert!(GridRows::open(&path, "fnv1a64:0000000000000000", &schema, 20).is_none());
        assert!(GridRows::open(&path, &hash, &schema, 19).is_none());
        assert!(GridRows::open(&path, &hash, &schema, 21).is_none());
        let other = DesignSchema::for_axes(&["q_order".to_string()], false);
        assert!(GridRows::open(&path, &hash, &other, 20).is_none());
        // a torn last line, rows out of order, a missing file
        let torn = &bytes[..bytes.len() - 1];
        std::fs::write(&path, torn).unwrap();
        assert!(GridRows::open(&path, &content_hash(torn), &schema, 20).is_none());
        let schema_lines = schema.header_line();
        let mut swapped = schema_lines.clone();
        swapped.extend(row(1).to_line());
        swapped.extend(row(0).to_line());
        std::fs::write(&path, &swapped).unwrap();
        assert!(GridRows::open(&path, &content_hash(&swapped), &schema, 2).is_none());
        std::fs::remove_file(&path).unwrap();
        assert!(GridRows::open(&path, &hash, &schema, 20).is_none());
    }
}
