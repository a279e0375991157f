//! The one CSV reader of the tool's tables: small ones (frontier.csv,
//! responses.csv) whole as a [`Table`], large ones (designs.csv) streamed
//! row by row through a [`TableStream`]. Errors name the file.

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
        let mut stream = TableStream::from_bytes(bytes, file)?;
        let mut rows = Vec::new();
        for r in stream.records() {
            rows.push(r?.iter().map(str::to_string).collect());
        }
        Ok(Self {
            file: file.to_string(),
            header: stream.header,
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

/// A CSV table read row by row: its header, then its records.
pub struct TableStream<R: std::io::Read> {
    pub file: String,
    pub header: Vec<String>,
    reader: csv::Reader<R>,
}

impl TableStream<std::fs::File> {
    /// Opens `path` and reads its header.
    pub fn open(path: &Path) -> Result<Self, RecordError> {
        let file = path.display().to_string();
        let f = std::fs::File::open(path).map_err(|source| RecordError::Io {
            path: file.clone(),
            source,
        })?;
        Self::new(f, file)
    }
}

impl<'b> TableStream<&'b [u8]> {
    /// The table in `bytes` (read from `file`).
    pub fn from_bytes(bytes: &'b [u8], file: &str) -> Result<Self, RecordError> {
        Self::new(bytes, file.to_string())
    }
}

impl<R: std::io::Read> TableStream<R> {
    fn new(source: R, file: String) -> Result<Self, RecordError> {
        let mut reader = csv::Reader::from_reader(source);
        let header = header_of(&mut reader, &file)?;
        Ok(Self {
            file,
            header,
            reader,
        })
    }

    /// The column `name`, if the header has it.
    pub fn col(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// The records after the header; an error names the file.
    pub fn records(&mut self) -> impl Iterator<Item = Result<csv::StringRecord, RecordError>> + '_ {
        let file = &self.file;
        self.reader.records().map(move |r| {
            r.map_err(|e| RecordError::Input {
                file: file.clone(),
                message: e.to_string(),
            })
        })
    }
}

/// A CSV reader's header row, or an error naming the file.
fn header_of<R: std::io::Read>(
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
