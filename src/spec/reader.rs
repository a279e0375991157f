//! Reading TOML tables with errors that name the file and the key: the
//! [`Reader`] over one table, conversions of values ([`FromValue`]) and
//! the `--set` value syntax.

use std::collections::HashSet;

use toml::{Table, Value};

use super::SpecError;

pub(crate) fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
    (line, col)
}

/// A TOML key as written in a dotted path: bare when it can be, quoted
/// otherwise.
pub(crate) fn quote_key(k: &str) -> String {
    if !k.is_empty()
        && k.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        k.to_string()
    } else {
        format!("\"{k}\"")
    }
}

/// "a string", "an integer", ... for error messages.
pub(crate) fn type_name(v: &Value) -> &'static str {
    match v {
        Value::String(_) => "a string",
        Value::Integer(_) => "an integer",
        Value::Float(_) => "a float",
        Value::Boolean(_) => "a boolean",
        Value::Datetime(_) => "a datetime",
        Value::Array(_) => "an array",
        Value::Table(_) => "a table",
    }
}

pub(crate) fn expected(what: &str, got: &Value) -> String {
    format!("expected {what}, got {}", type_name(got))
}

pub(crate) fn value_f64(v: &Value) -> Option<f64> {
    match v {
        Value::Float(f) => Some(*f),
        Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

pub(crate) fn value_usize(v: &Value) -> Option<usize> {
    match v {
        Value::Integer(i) if *i >= 0 => Some(*i as usize),
        _ => None,
    }
}

/// Conversion of a TOML value, with a description of what was expected.
pub(crate) trait FromValue: Sized {
    fn from_value(v: &Value) -> Result<Self, String>;
}

impl FromValue for f64 {
    fn from_value(v: &Value) -> Result<Self, String> {
        match value_f64(v) {
            Some(f) if f.is_finite() => Ok(f),
            Some(f) => Err(format!("expected a finite number, got {f}")),
            None => Err(expected("a number", v)),
        }
    }
}

impl FromValue for usize {
    fn from_value(v: &Value) -> Result<Self, String> {
        value_usize(v).ok_or_else(|| match v {
            Value::Integer(i) => format!("expected a non-negative integer, got {i}"),
            _ => expected("a non-negative integer", v),
        })
    }
}

impl FromValue for bool {
    fn from_value(v: &Value) -> Result<Self, String> {
        v.as_bool().ok_or_else(|| expected("true or false", v))
    }
}

impl FromValue for String {
    fn from_value(v: &Value) -> Result<Self, String> {
        v.as_str()
            .map(str::to_string)
            .ok_or_else(|| expected("a string", v))
    }
}

impl FromValue for Vec<f64> {
    fn from_value(v: &Value) -> Result<Self, String> {
        let a = v
            .as_array()
            .ok_or_else(|| expected("an array of numbers", v))?;
        a.iter()
            .enumerate()
            .map(|(i, x)| f64::from_value(x).map_err(|m| format!("entry {i}: {m}")))
            .collect()
    }
}

impl FromValue for Vec<Vec<f64>> {
    fn from_value(v: &Value) -> Result<Self, String> {
        let a = v
            .as_array()
            .ok_or_else(|| expected("an array of rows (arrays of numbers)", v))?;
        a.iter()
            .enumerate()
            .map(|(i, x)| Vec::<f64>::from_value(x).map_err(|m| format!("row {i}: {m}")))
            .collect()
    }
}

/// Reads a table's keys, remembering which were used, so that unknown keys
/// are reported by [`Reader::finish`].
pub(crate) struct Reader<'a> {
    /// The file, for errors.
    pub(crate) file: &'a str,
    /// The table's dotted key (empty at the top).
    pub(crate) path: String,
    pub(crate) table: &'a Table,
    /// Keys read so far ([`Reader::finish`] refuses the others).
    used: HashSet<String>,
}

impl<'a> Reader<'a> {
    pub(crate) fn new(file: &'a str, path: &str, table: &'a Table) -> Self {
        Self {
            file,
            path: path.to_string(),
            table,
            used: HashSet::new(),
        }
    }

    pub(crate) fn path_of(&self, key: &str) -> String {
        if self.path.is_empty() {
            quote_key(key)
        } else {
            format!("{}.{}", self.path, quote_key(key))
        }
    }

    pub(crate) fn err(&self, key: &str, msg: impl Into<String>) -> SpecError {
        SpecError::new(self.file, self.path_of(key), msg)
    }

    pub(crate) fn raw(&mut self, key: &str) -> Option<&'a Value> {
        self.used.insert(key.to_string());
        self.table.get(key)
    }

    pub(crate) fn opt<T: FromValue>(&mut self, key: &str) -> Result<Option<T>, SpecError> {
        match self.raw(key) {
            None => Ok(None),
            Some(v) => T::from_value(v).map(Some).map_err(|m| self.err(key, m)),
        }
    }

    /// A required key; when it is missing and the table holds an unknown
    /// key near it (a misspelling), the error names that key instead.
    pub(crate) fn req<T: FromValue>(&mut self, key: &str) -> Result<T, SpecError> {
        if let Some(v) = self.opt(key)? {
            return Ok(v);
        }
        let near = self
            .table
            .keys()
            .filter(|k| !self.used.contains(k.as_str()))
            .find(|k| nearest(k, [key]).is_some());
        Err(match near {
            Some(k) => self.err(k, format!("unknown key (did you mean `{key}`?)")),
            None => self.err(key, "missing (required)"),
        })
    }

    pub(crate) fn opt_table(&mut self, key: &str) -> Result<Option<Table>, SpecError> {
        match self.raw(key) {
            None => Ok(None),
            Some(Value::Table(t)) => Ok(Some(t.clone())),
            Some(v) => Err(self.err(key, expected("a table", v))),
        }
    }

    pub(crate) fn table(&mut self, key: &str) -> Result<Reader<'a>, SpecError> {
        match self.raw(key) {
            None => Err(self.err(key, "missing (required table)")),
            Some(Value::Table(t)) => Ok(Reader::new(self.file, &self.path_of(key), t)),
            Some(v) => Err(self.err(key, expected("a table", v))),
        }
    }

    pub(crate) fn finish(&self) -> Result<(), SpecError> {
        for k in self.table.keys() {
            if !self.used.contains(k.as_str()) {
                let known: Vec<&String> = {
                    let mut v: Vec<&String> = self.used.iter().collect();
                    v.sort();
                    v
                };
                let known: Vec<&str> = known.iter().map(|s| s.as_str()).collect();
                let hint = nearest(k, known.iter().copied())
                    .map(|n| format!("did you mean `{n}`? "))
                    .unwrap_or_default();
                return Err(self.err(
                    k,
                    format!("unknown key ({hint}expected one of: {})", known.join(", ")),
                ));
            }
        }
        Ok(())
    }
}

/// The candidate nearest to `word` in edits (insertions, deletions,
/// substitutions, case ignored), when it is within a quarter of its
/// length (at most 3 edits; none for words under 4 letters, where `ki`
/// and `kp` are two keys, not a misspelling): a likely misspelling.
pub(crate) fn nearest<'c>(
    word: &str,
    candidates: impl IntoIterator<Item = &'c str>,
) -> Option<&'c str> {
    let w: Vec<char> = word.to_lowercase().chars().collect();
    let distance = |c: &str| -> usize {
        let c: Vec<char> = c.to_lowercase().chars().collect();
        let mut row: Vec<usize> = (0..=c.len()).collect();
        for (i, a) in w.iter().enumerate() {
            let mut prev = row[0];
            row[0] = i + 1;
            for (j, b) in c.iter().enumerate() {
                let next = (prev + usize::from(a != b))
                    .min(row[j] + 1)
                    .min(row[j + 1] + 1);
                prev = row[j + 1];
                row[j + 1] = next;
            }
        }
        row[c.len()]
    };
    let limit = (w.len() / 4).min(3);
    candidates
        .into_iter()
        .map(|c| (distance(c), c))
        .filter(|(d, _)| *d <= limit && *d > 0)
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

/// Parses the VALUE of `--set KEY=VALUE` as a TOML value; a bare word
/// that is not valid TOML is taken as a string.
pub(crate) fn parse_set_value(text: &str) -> Value {
    let doc = format!("v = {text}");
    match doc.parse::<Table>() {
        Ok(mut t) => t.remove("v").unwrap_or(Value::String(text.to_string())),
        Err(_) => Value::String(text.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_misspelling_finds_its_key() {
        let keys = ["settle_time", "steady_error"];
        assert_eq!(nearest("steady_eror", keys), Some("steady_error"));
        assert_eq!(nearest("qorder", ["q_order", "horizon"]), Some("q_order"));
        assert_eq!(
            nearest("uper", ["upper", "lower", "desired"]),
            Some("upper")
        );
        assert_eq!(nearest("banana", ["upper", "lower"]), None);
        // the same word is no misspelling, nor a short one
        assert_eq!(nearest("upper", ["upper"]), None);
        assert_eq!(nearest("ki", ["kp"]), None);
    }
}
