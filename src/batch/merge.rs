//! `qsweep merge`: joins shard part files into one designs.csv, checking
//! that all parts come from the same sweep and every design_id appears
//! exactly once.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

use serde_json::{Value, json};

use super::{RunError, atomic_write};

/// What a merge produced.
#[derive(Debug, Clone)]
pub struct MergeSummary {
    pub csv: PathBuf,
    pub rows: u64,
    pub parts: usize,
}

struct Part {
    csv: PathBuf,
    meta: Value,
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
            let meta: Value = std::fs::read(&json)
                .ok()
                .and_then(|b| serde_json::from_slice(&b).ok())
                .ok_or_else(|| {
                    bad(format!(
                        "{}: missing or unreadable (needed for {n})",
                        json.display()
                    ))
                })?;
            let index = meta["shard"]["index"].as_u64();
            let count = meta["shard"]["count"].as_u64();
            let (Some(index), Some(count)) = (index, count) else {
                return Err(bad(format!(
                    "{}: not the run file of a shard",
                    json.display()
                )));
            };
            if meta["complete"] != Value::Bool(true) {
                return Err(bad(format!(
                    "{}: shard {index}/{count} did not finish ({} of {} designs): resume it first",
                    d.join(&n).display(),
                    meta["finished"],
                    meta["designs"]
                )));
            }
            parts.push(Part {
                csv: d.join(&n),
                meta,
                index,
                count,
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

/// Merges the part files found in `dirs` into `out_dir/designs.csv` and
/// `out_dir/run.json`.
pub fn merge(dirs: &[PathBuf], out_dir: &Path, force: bool) -> Result<MergeSummary, RunError> {
    let bad = RunError::Merge;
    let parts = find_parts(dirs)?;
    let first = &parts[0];
    let hash = first.meta["sweep_hash"].clone();
    let total = first.meta["grid_designs"]
        .as_u64()
        .ok_or_else(|| bad(format!("{}: no grid_designs", first.csv.display())))?;
    for p in &parts {
        if p.meta["sweep_hash"] != hash {
            return Err(bad(format!(
                "{} comes from another sweep (hash {} vs {})",
                p.csv.display(),
                p.meta["sweep_hash"],
                hash
            )));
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
    let csv_out = out_dir.join("designs.csv");
    if csv_out.exists() && !force {
        return Err(RunError::Exists(format!(
            "{} exists: use --force to overwrite it",
            csv_out.display()
        )));
    }
    std::fs::create_dir_all(out_dir).map_err(|source| RunError::Io {
        path: out_dir.display().to_string(),
        source,
    })?;
    let mut readers = Vec::new();
    let mut header: Option<Vec<u8>> = None;
    for p in &parts {
        let f = File::open(&p.csv).map_err(|e| bad(format!("{}: {e}", p.csv.display())))?;
        let mut r = BufReader::new(f);
        let mut h = Vec::new();
        r.read_until(b'\n', &mut h)
            .map_err(|e| bad(format!("{}: {e}", p.csv.display())))?;
        match &header {
            None => header = Some(h),
            Some(h0) if *h0 != h => {
                return Err(bad(format!(
                    "{}: its header differs from the other parts'",
                    p.csv.display()
                )));
            }
            _ => {}
        }
        readers.push(r);
    }
    let header = header.expect("at least one part");
    let next = |r: &mut BufReader<File>, path: &Path| -> Result<Option<(u64, Vec<u8>)>, RunError> {
        let mut line = Vec::new();
        let n = r
            .read_until(b'\n', &mut line)
            .map_err(|e| bad(format!("{}: {e}", path.display())))?;
        if n == 0 {
            return Ok(None);
        }
        if line.last() != Some(&b'\n') {
            return Err(bad(format!("{}: its last line is torn", path.display())));
        }
        let id = line
            .split(|b| *b == b',')
            .next()
            .and_then(|f| std::str::from_utf8(f).ok())
            .and_then(|s| s.parse::<u64>().ok())
            .ok_or_else(|| bad(format!("{}: a row without a design_id", path.display())))?;
        Ok(Some((id, line)))
    };
    let tmp = out_dir.join(".designs.csv.tmp");
    let io = |source| RunError::Io {
        path: tmp.display().to_string(),
        source,
    };
    let mut out = std::io::BufWriter::new(File::create(&tmp).map_err(io)?);
    out.write_all(&header).map_err(io)?;
    let mut heap = BinaryHeap::new();
    let mut lines: Vec<Option<Vec<u8>>> = vec![None; readers.len()];
    for (i, r) in readers.iter_mut().enumerate() {
        if let Some((id, line)) = next(r, &parts[i].csv)? {
            heap.push(Reverse((id, i)));
            lines[i] = Some(line);
        }
    }
    let mut expected = 0u64;
    let result = (|| {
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
            out.write_all(lines[i].as_ref().expect("queued"))
                .map_err(io)?;
            expected += 1;
            match next(&mut readers[i], &parts[i].csv)? {
                Some((nid, line)) => {
                    heap.push(Reverse((nid, i)));
                    lines[i] = Some(line);
                }
                None => lines[i] = None,
            }
        }
        if expected != total {
            return Err(bad(format!(
                "design {expected} is missing (the grid has {total})"
            )));
        }
        out.flush().map_err(io)?;
        out.get_ref().sync_all().map_err(io)?;
        Ok(())
    })();
    if let Err(e) = result {
        drop(out);
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    drop(out);
    std::fs::rename(&tmp, &csv_out).map_err(|source| RunError::Io {
        path: csv_out.display().to_string(),
        source,
    })?;
    let mut counts = serde_json::Map::new();
    let mut feasible = 0u64;
    for p in &parts {
        if let Some(m) = p.meta["status_counts"].as_object() {
            for (k, v) in m {
                let c =
                    counts.get(k).and_then(Value::as_u64).unwrap_or(0) + v.as_u64().unwrap_or(0);
                counts.insert(k.clone(), json!(c));
            }
        }
        feasible += p.meta["feasible"].as_u64().unwrap_or(0);
    }
    let meta = json!({
        "tool": format!("qsweep {}", env!("CARGO_PKG_VERSION")),
        "sweep_file": first.meta["sweep_file"],
        "sweep_hash": hash,
        "name": first.meta["name"],
        "axes": first.meta["axes"],
        "grid_designs": total,
        "shard": null,
        "designs": total,
        "complete": true,
        "finished": total,
        "merged_from": parts.iter().map(|p| p.csv.display().to_string()).collect::<Vec<_>>(),
        "status_counts": counts,
        "feasible": feasible,
        "wall_time_s": parts.iter().map(|p| p.meta["wall_time_s"].as_f64().unwrap_or(0.0)).sum::<f64>(),
    });
    let mut b = serde_json::to_vec_pretty(&meta).expect("json");
    b.push(b'\n');
    atomic_write(&out_dir.join("run.json"), &b)?;
    Ok(MergeSummary {
        csv: csv_out,
        rows: total,
        parts: parts.len(),
    })
}
