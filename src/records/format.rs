//! Numbers as the tables and pictures write them, and JSON as the records
//! are written: the one formatter below every output (the batch records, the design report, the SVG
//! labels), so that none of them imports another for it.

/// A number in the shortest form that round-trips, in plain notation for
/// magnitudes in `plain` and scientific notation otherwise (0 is `0`):
/// the one number formatter of the tables ([`fmt_num`]) and the pictures'
/// labels (`plot::svg::tick_label`).
pub fn shortest(x: f64, plain: std::ops::Range<f64>) -> String {
    if x == 0.0 {
        "0".into()
    } else if x.is_finite() && plain.contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// A table cell's number: [`shortest`], plain from 1e-5 to 1e16.
pub fn fmt_num(x: f64) -> String {
    shortest(x, 1e-5..1e16)
}

/// A table cell read back: `Some(None)` for an empty cell, `Some(Some(v))`
/// for a value, `None` when the cell is neither (not a `T`).
pub fn parse_cell<T: std::str::FromStr>(s: &str) -> Option<Option<T>> {
    if s.is_empty() {
        Some(None)
    } else {
        s.parse().ok().map(Some)
    }
}

/// `x` rounded to `digits` significant digits (for labels: 0.9500000000000001
/// prints as 0.95).
pub fn round_sig(x: f64, digits: i32) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let e = x.abs().log10().floor() as i32;
    let f = 10f64.powi(digits - 1 - e);
    (x * f).round() / f
}

/// An axis' label: its name, with its unit (run.json's `units`) when it
/// has one: `settle_time [s]`.
pub fn axis_label(name: &str, units: &std::collections::BTreeMap<String, String>) -> String {
    match units.get(name) {
        Some(u) => format!("{name} [{u}]"),
        None => name.to_string(),
    }
}

/// A JSON record as every JSON file of a run or a design is written:
/// pretty, keys sorted (through a `serde_json::Value`, whatever the field
/// order), a final newline.
pub fn json_bytes(record: &impl serde::Serialize) -> Vec<u8> {
    let v = serde_json::to_value(record).expect("serializable");
    let mut b = serde_json::to_vec_pretty(&v).expect("json");
    b.push(b'\n');
    b
}

#[cfg(test)]
mod tests {
    use super::fmt_num;

    #[test]
    fn numbers_round_trip() {
        for x in [0.1, 1.0 / 3.0, -2.5e-9, 1e20, 0.30000000000000004, 123.0] {
            assert_eq!(fmt_num(x).parse::<f64>().unwrap(), x);
        }
        assert_eq!(fmt_num(0.35), "0.35");
        assert_eq!(fmt_num(1e-7), "1e-7");
    }
}
