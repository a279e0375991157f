//! `qsweep merge`: joins shard part files into one designs.csv, checking
//! that all parts come from the same sweep, tool and solver, that each part
//! file is the one its run.part-K-of-N.json describes (its content hash),
//! and that every design_id appears exactly once.

use crate::records::run_dir::{DESIGNS_CSV, RUN_JSON};
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

use super::{RunError, atomic_write};
use crate::records::designs::DesignSchema;
use crate::records::files::{create_dir_clean, remove_created};
use crate::records::manifest::{Fnv64, GridManifest, RunManifest, tool_version};

/// What a merge did.
#[derive(Debug, Clone)]
pub struct MergeSummary {
    pub csv: PathBuf,
    pub rows: u64,
    pub parts: usize,
}

impl std::fmt::Display for MergeSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "merged {} parts, {} designs into {}",
            self.parts,
            self.rows,
            self.csv.display()
        )
    }
}

/// One shard's part file and its manifest.
struct Part {
    csv: PathBuf,
    meta: RunManifest,
    grid: GridManifest,
    index: u64,
    count: u64,
}

fn find_parts(dirs: &[PathBuf]) -> Result<Vec<Part>, RunError> {
    let bad = RunError::Merge;
    let mut parts = Vec::new();
    for d in dirs {
        let entries = std::fs::read_dir(d).map_err(|e| bad(format!("{}: {e}", d.display())))?;
        let mut names: Vec<String> = entries
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with("designs.part-") && n.ends_with(".csv"))
            .collect();
        names.sort();
        for n in names {
            let stem = &n["designs.".len()..n.len() - ".csv".len()];
            let json = d.join(format!("run.{stem}.json"));
            let meta = RunManifest::read(&json).ok_or_else(|| {
                bad(format!(
                    "{}: missing or unreadable (needed for {n})",
                    json.display()
                ))
            })?;
            let Some((grid, shard)) = meta.grid.clone().and_then(|g| g.shard.map(|s| (g, s)))
            else {
                return Err(bad(format!(
                    "{}: not the run file of a shard",
                    json.display()
                )));
            };
            if !meta.complete || grid.finished != grid.designs {
                return Err(bad(format!(
                    "{}: shard {}/{} did not finish ({} of {} designs): resume it first",
                    d.join(&n).display(),
                    shard.index,
                    shard.count,
                    grid.finished,
                    grid.designs
                )));
            }
            parts.push(Part {
                csv: d.join(&n),
                meta,
                grid,
                index: shard.index,
                count: shard.count,
            });
        }
    }
    if parts.is_empty() {
        return Err(bad(
            "no part files (designs.part-K-of-N.csv) in the given directories".into(),
        ));
    }
    Ok(parts)
}

/// Checks that the parts belong together: one sweep, tool and solver, one
/// shard count, each shard once.
fn check_parts(parts: &[Part]) -> Result<(), RunError> {
    let bad = RunError::Merge;
    let first = &parts[0];
    for p in parts {
        let differs = |what: &str, a: &str, b: &str| {
            bad(format!(
                "{} comes from another {what} ({a} vs {b} of {})",
                p.csv.display(),
                first.csv.display()
            ))
        };
        if p.meta.sweep_hash != first.meta.sweep_hash {
            return Err(differs("sweep", &p.meta.sweep_hash, &first.meta.sweep_hash));
        }
        if p.meta.solver != first.meta.solver {
            let s = |m: &RunManifest| m.solver.clone().unwrap_or_else(|| "?".into());
            return Err(differs(
                "solver",
                &format!("--solver {}", s(&p.meta)),
                &format!("--solver {}", s(&first.meta)),
            ));
        }
        if p.meta.tool != first.meta.tool {
            return Err(differs("tool version", &p.meta.tool, &first.meta.tool));
        }
        if p.count != first.count {
            return Err(bad(format!(
                "{} is a part of {} shards, {} of {}",
                p.csv.display(),
                p.count,
                first.csv.display(),
                first.count
            )));
        }
    }
    for k in 1..=first.count {
        let n = parts.iter().filter(|p| p.index == k).count();
        if n == 0 {
            return Err(bad(format!("shard {k}/{} is missing", first.count)));
        }
        if n > 1 {
            return Err(bad(format!("shard {k}/{} is given {n} times", first.count)));
        }
    }
    Ok(())
}

/// A part file read line by line, hashed as it is read.
struct PartReader {
    reader: BufReader<File>,
    hash: Fnv64,
}

impl PartReader {
    /// The next row and its design_id, None at the end.
    fn next(&mut self, path: &Path) -> Result<Option<(u64, Vec<u8>)>, RunError> {
        let bad = RunError::Merge;
        let mut line = Vec::new();
        let n = self
            .reader
            .read_until(b'\n', &mut line)
            .map_err(|e| bad(format!("{}: {e}", path.display())))?;
        if n == 0 {
            return Ok(None);
        }
        if line.last() != Some(&b'\n') {
            return Err(bad(format!("{}: its last line is torn", path.display())));
        }
        self.hash.update(&line);
        // design_id is the first column of every designs table
        let id = line
            .split(|b| *b == b',')
            .next()
            .and_then(|f| std::str::from_utf8(f).ok())
            .and_then(|s| s.parse::<u64>().ok())
            .ok_or_else(|| bad(format!("{}: a row without a design_id", path.display())))?;
        Ok(Some((id, line)))
    }
}

/// Joins the parts found in `dirs` into `out_dir/designs.csv` and
/// `out_dir/run.json` (refusing to overwrite without `force`). A refused
/// merge writes nothing and leaves no new directory behind.
pub fn merge(dirs: &[PathBuf], out_dir: &Path, force: bool) -> Result<MergeSummary, RunError> {
    let bad = RunError::Merge;
    let parts = find_parts(dirs)?;
    check_parts(&parts)?;
    let first = &parts[0];
    let total = first.grid.grid_designs;
    let csv_out = out_dir.join(DESIGNS_CSV);
    if csv_out.exists() && !force {
        return Err(RunError::Exists(format!(
            "{} exists: use --force to overwrite it",
            csv_out.display()
        )));
    }
    let mut readers = Vec::new();
    let mut header: Option<Vec<u8>> = None;
    for p in &parts {
        let f = File::open(&p.csv).map_err(|e| bad(format!("{}: {e}", p.csv.display())))?;
        let mut r = BufReader::new(f);
        let mut h = Vec::new();
        r.read_until(b'\n', &mut h)
            .map_err(|e| bad(format!("{}: {e}", p.csv.display())))?;
        let names: Vec<String> = String::from_utf8_lossy(&h)
            .trim_end()
            .split(',')
            .map(String::from)
            .collect();
        if DesignSchema::from_header(&names).is_none() {
            return Err(bad(format!(
                "{}: not a designs table (its header)",
                p.csv.display()
            )));
        }
        match &header {
            None => header = Some(h.clone()),
            Some(h0) if *h0 != h => {
                return Err(bad(format!(
                    "{}: its header differs from the other parts'",
                    p.csv.display()
                )));
            }
            _ => {}
        }
        let mut hash = Fnv64::default();
        hash.update(&h);
        readers.push(PartReader { reader: r, hash });
    }
    let header = header.expect("at least one part");
    let created = create_dir_clean(out_dir)?;
    // the output directory is a run directory: one process at a time
    let _lock = match crate::records::lock::RunDirLock::acquire(out_dir) {
        Ok(l) => l,
        Err(e) => {
            remove_created(&created);
            return Err(e.into());
        }
    };
    let tmp = crate::records::files::temp_path(&out_dir.join(DESIGNS_CSV));
    let result = write_merged(&parts, &mut readers, &header, &tmp, total);
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        drop(_lock);
        remove_created(&created);
        return Err(e);
    }
    std::fs::rename(&tmp, &csv_out).map_err(|source| RunError::Io {
        path: csv_out.display().to_string(),
        source,
    })?;
    let mut grid = first.grid.clone();
    grid.shard = None;
    grid.designs = total;
    grid.finished = total;
    grid.resumed_from = 0;
    grid.status_counts.clear();
    grid.feasible = 0;
    grid.wall_time_s = 0.0;
    grid.fast_fallbacks = 0;
    grid.warm_started = 0;
    grid.design_median_us = None;
    grid.parallel_efficiency = None;
    grid.stage_seconds = Default::default();
    for p in &parts {
        for (k, v) in &p.grid.status_counts {
            *grid.status_counts.entry(k.clone()).or_default() += v;
        }
        grid.feasible += p.grid.feasible;
        grid.wall_time_s += p.grid.wall_time_s;
        grid.fast_fallbacks += p.grid.fast_fallbacks;
        grid.warm_started += p.grid.warm_started;
        let s = &p.grid.stage_seconds;
        grid.stage_seconds.design_lp += s.design_lp;
        grid.stage_seconds.verification += s.verification;
        grid.stage_seconds.gamma_limit += s.gamma_limit;
        grid.stage_seconds.format += s.format;
    }
    grid.designs_per_second = if grid.wall_time_s > 0.0 {
        total as f64 / grid.wall_time_s
    } else {
        0.0
    };
    grid.threads = parts.iter().map(|p| p.grid.threads).sum();
    grid.merged_from = Some(parts.iter().map(|p| p.csv.display().to_string()).collect());
    grid.designs_hash = Some(result.expect("checked").hex());
    let meta = RunManifest {
        tool: tool_version(),
        grid: Some(grid),
        complete: true,
        frontier: None,
        ..first.meta.clone()
    };
    atomic_write(&out_dir.join(RUN_JSON), &meta.to_bytes())?;
    Ok(MergeSummary {
        csv: csv_out,
        rows: total,
        parts: parts.len(),
    })
}

/// Streams the parts, in design_id order, into `tmp`; checks every id once
/// and each part's content hash. Returns the merged file's hash.
fn write_merged(
    parts: &[Part],
    readers: &mut [PartReader],
    header: &[u8],
    tmp: &Path,
    total: u64,
) -> Result<Fnv64, RunError> {
    let bad = RunError::Merge;
    let io = |source| RunError::Io {
        path: tmp.display().to_string(),
        source,
    };
    let mut out = std::io::BufWriter::new(File::create(tmp).map_err(io)?);
    out.write_all(header).map_err(io)?;
    let mut merged = Fnv64::default();
    merged.update(header);
    let mut heap = BinaryHeap::new();
    let mut lines: Vec<Option<Vec<u8>>> = vec![None; readers.len()];
    for (i, r) in readers.iter_mut().enumerate() {
        if let Some((id, line)) = r.next(&parts[i].csv)? {
            heap.push(Reverse((id, i)));
            lines[i] = Some(line);
        }
    }
    let mut expected = 0u64;
    while let Some(Reverse((id, i))) = heap.pop() {
        if id < expected {
            return Err(bad(format!(
                "design {id} appears more than once ({})",
                parts[i].csv.display()
            )));
        }
        if id > expected {
            return Err(bad(format!("design {expected} is missing")));
        }
        let line = lines[i].take().expect("queued");
        out.write_all(&line).map_err(io)?;
        merged.update(&line);
        expected += 1;
        if let Some((nid, line)) = readers[i].next(&parts[i].csv)? {
            heap.push(Reverse((nid, i)));
            lines[i] = Some(line);
        }
    }
    if expected != total {
        return Err(bad(format!(
            "design {expected} is missing (the grid has {total})"
        )));
    }
    for (p, r) in parts.iter().zip(readers.iter()) {
        let want = p.grid.designs_hash.as_deref();
        if want != Some(r.hash.hex().as_str()) {
            return Err(bad(format!(
                "{} is not the file its run.{}.json describes (content hash {} vs {}): re-run the shard",
                p.csv.display(),
                format_args!("part-{}-of-{}", p.index, p.count),
                r.hash.hex(),
                want.unwrap_or("none recorded")
            )));
        }
    }
    out.flush().map_err(io)?;
    out.get_ref().sync_all().map_err(io)?;
    Ok(merged)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::records::manifest::{ShardRecord, content_hash};

    /// Writes shard `index` of `count` holding the rows `ids` of a grid of
    /// `total` designs over one axis, with its manifest.
    fn part(dir: &Path, index: u64, count: u64, ids: &[u64], total: u64, solver: &str) {
        let schema = DesignSchema::for_axes(&["x".to_string()], false);
        let mut csv = schema.header_line();
        for id in ids {
            csv.extend(format!("{id},{id},solved,0.5,true,true,n->u,3,0.25\n").bytes());
        }
        let stem = format!("part-{index}-of-{count}");
        std::fs::write(dir.join(format!("designs.{stem}.csv")), &csv).unwrap();
        let m = RunManifest {
            tool: tool_version(),
            sweep_file: "s.toml".into(),
            sweep_hash: content_hash(b"sweep"),
            name: "s".into(),
            solver: Some(solver.into()),
            gamma_limit: None,
            units: Default::default(),
            frontier_peak: None,
            plot: Default::default(),
            complete: true,
            grid: Some(GridManifest {
                axes: Vec::new(),
                grid_designs: total,
                shard: Some(ShardRecord { index, count }),
                designs: ids.len() as u64,
                finished: ids.len() as u64,
                resumed_from: 0,
                status_counts: [("solved".to_string(), ids.len() as u64)].into(),
                feasible: ids.len() as u64,
                wall_time_s: 1.0,
                designs_per_second: 1.0,
                threads: 1,
                fast_fallbacks: 0,
                warm_started: 0,
                design_median_us: None,
                stage_seconds: Default::default(),
                parallel_efficiency: None,
                designs_hash: Some(content_hash(&csv)),
                merged_from: None,
            }),
            frontier: None,
        };
        std::fs::write(dir.join(format!("run.{stem}.json")), m.to_bytes()).unwrap();
    }

    fn merged(dir: &Path) -> Result<MergeSummary, RunError> {
        merge(&[dir.to_path_buf()], &dir.join("out"), false)
    }

    #[test]
    fn parts_interleave_into_design_id_order_with_a_manifest() {
        let d = tempfile::tempdir().unwrap();
        part(d.path(), 1, 2, &[0, 1, 4], 6, "fast");
        part(d.path(), 2, 2, &[2, 3, 5], 6, "fast");
        let s = merged(d.path()).unwrap();
        assert_eq!((s.rows, s.parts), (6, 2));
        let text = std::fs::read_to_string(&s.csv).unwrap();
        let ids: Vec<&str> = text.lines().skip(1).map(|l| &l[..1]).collect();
        assert_eq!(ids, ["0", "1", "2", "3", "4", "5"]);
        let m = RunManifest::read(&d.path().join("out/run.json")).unwrap();
        let g = m.grid.unwrap();
        assert!(m.complete && g.shard.is_none());
        assert_eq!((g.finished, g.status_counts["solved"]), (6, 6));
        assert_eq!(g.designs_hash, Some(content_hash(text.as_bytes())));
    }

    #[test]
    fn a_merge_into_a_directory_in_use_is_refused() {
        let d = tempfile::tempdir().unwrap();
        part(d.path(), 1, 1, &[0, 1], 2, "fast");
        let out = d.path().join("out");
        std::fs::create_dir(&out).unwrap();
        let held = crate::records::lock::RunDirLock::acquire(&out).unwrap();
        let e = merged(d.path()).expect_err("in use");
        assert!(matches!(e, RunError::Busy(_)), "{e}");
        assert!(!out.join("designs.csv").exists());
        drop(held);
        assert_eq!(merged(d.path()).unwrap().rows, 2);
    }

    #[test]
    fn missing_duplicated_or_foreign_parts_are_refused_and_nothing_is_written() {
        type Case = (&'static str, fn(&Path));
        let cases: [Case; 5] = [
            ("missing", |d| part(d, 1, 2, &[0, 1], 4, "fast")),
            ("design 2 is missing", |d| {
                part(d, 1, 2, &[0, 1], 4, "fast");
                part(d, 2, 2, &[3], 4, "fast");
            }),
            ("more than once", |d| {
                part(d, 1, 2, &[0, 1, 2], 4, "fast");
                part(d, 2, 2, &[2, 3], 4, "fast");
            }),
            ("solver", |d| {
                part(d, 1, 2, &[0, 1], 4, "fast");
                part(d, 2, 2, &[2, 3], 4, "clarabel");
            }),
            ("content hash", |d| {
                part(d, 1, 2, &[0, 1], 4, "fast");
                part(d, 2, 2, &[2, 3], 4, "fast");
                let p = d.join("designs.part-2-of-2.csv");
                let text = std::fs::read_to_string(&p).unwrap().replace("0.5", "0.6");
                std::fs::write(p, text).unwrap();
            }),
        ];
        for (says, make) in cases {
            let d = tempfile::tempdir().unwrap();
            make(d.path());
            let e = merged(d.path()).expect_err(says).to_string();
            assert!(e.contains(says), "{says}: {e}");
            assert!(!d.path().join("out").exists(), "{says}: an out folder");
        }
    }
}
