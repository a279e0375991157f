//! The CSV tables the plots read: small ones (frontier.csv) whole, large
//! ones (designs.csv) streamed row by row.

use std::path::Path;

use super::RecordError;

/// A whole CSV table of strings.
#[derive(Debug, Clone)]
pub struct Table {
    pub file: String,
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Table {
    pub fn read(path: &Path) -> Result<Self, RecordError> {
        let file = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| RecordError::Io {
            path: file.clone(),
            source,
        })?;
        Self::parse(&bytes, &file)
    }

    pub fn parse(bytes: &[u8], file: &str) -> Result<Self, RecordError> {
        let err = |m: String| RecordError::Input {
            file: file.to_string(),
            message: m,
        };
        let mut rd = csv::Reader::from_reader(bytes);
        let header = header_of(&mut rd, file)?;
        let mut rows = Vec::new();
        for r in rd.records() {
            let r = r.map_err(|e| err(e.to_string()))?;
            rows.push(r.iter().map(str::to_string).collect());
        }
        Ok(Self {
            file: file.to_string(),
            header,
            rows,
        })
    }

    pub fn col(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// The column `name`, or an error naming the file.
    pub fn need(&self, name: &str) -> Result<usize, RecordError> {
        self.col(name).ok_or_else(|| RecordError::Input {
            file: self.file.clone(),
            message: format!("expected a column `{name}`"),
        })
    }

    /// The number in row `r`, column `c` (None when empty).
    pub fn num(&self, r: usize, c: usize) -> Option<f64> {
        self.rows[r].get(c).and_then(|s| s.parse().ok())
    }
}

/// A CSV reader's header row, or an error naming the file.
pub fn header_of<R: std::io::Read>(
    rd: &mut csv::Reader<R>,
    file: &str,
) -> Result<Vec<String>, RecordError> {
    Ok(rd
        .headers()
        .map_err(|e| RecordError::Input {
            file: file.to_string(),
            message: e.to_string(),
        })?
        .iter()
        .map(str::to_string)
        .collect())
}

/// Axis columns of designs.csv: between `design_id` and `status`.
pub fn designs_axes(header: &[String], file: &str) -> Result<Vec<String>, RecordError> {
    match crate::records::designs::DesignSchema::from_header(header) {
        Some(s) if !s.axes.is_empty() => Ok(s.axes),
        _ => Err(RecordError::Input {
            file: file.to_string(),
            message: "expected designs.csv columns design_id,<axes>,status,...".into(),
        }),
    }
}

/// Distinct values in order of first appearance (exact equality: the
/// tables print every value in a round-trip format).
pub fn distinct(values: impl IntoIterator<Item = f64>) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for v in values {
        if !out.contains(&v) {
            out.push(v);
        }
    }
    out
}
