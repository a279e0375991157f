//! `[[baseline]]`: classical controllers evaluated on the same bounds.

use nalgebra::DMatrix;
use toml::Value;

use super::plant::read_poles;
use super::reader::{FromValue, Reader, expected};
use super::{BaselineKind, BaselineSpec, SpecError};
use crate::core::baseline::{GainChoice, poles_to_z};
use crate::core::lti::StateSpace;

/// A gain of a state-feedback baseline: `<key>` (z-plane poles) or
/// `<key>_s` (continuous-time poles, mapped by z = e^{s h}); dlqr when
/// neither is given.
pub(crate) fn read_gain_choice(r: &mut Reader, key: &str, h: f64) -> Result<GainChoice, SpecError> {
    let key_s = format!("{key}_s");
    match (r.raw(key), r.raw(&key_s)) {
        (Some(_), Some(_)) => Err(r.err(
            &key_s,
            format!("give either {key} (z-plane) or {key_s} (s-plane), not both"),
        )),
        (Some(v), None) => Ok(GainChoice::Poles(read_poles(r, key, v)?)),
        (None, Some(v)) => Ok(GainChoice::Poles(poles_to_z(&read_poles(r, &key_s, v)?, h))),
        (None, None) => Ok(GainChoice::Dlqr),
    }
}

/// `[[baseline]]` for a plant with `nu` actuators and `ny` measured
/// outputs: `pi`, `pid` and `state_feedback` need one of each (loop-at-a-
/// time designs); `ss` is a controller of ny inputs and nu outputs (b n×ny,
/// c nu×n, d nu×ny; plain lists and a number for one of each).
pub(crate) fn read_baselines(
    file: &str,
    v: &Value,
    h: f64,
    (nu, ny): (usize, usize),
) -> Result<Vec<BaselineSpec>, SpecError> {
    let arr = v
        .as_array()
        .ok_or_else(|| SpecError::new(file, "baseline", "expected [[baseline]] tables"))?;
    let mut out = Vec::new();
    for (i, e) in arr.iter().enumerate() {
        let path = format!("baseline[{i}]");
        let t = e
            .as_table()
            .ok_or_else(|| SpecError::new(file, path.clone(), expected("a table", e)))?;
        let mut r = Reader::new(file, &path, t);
        let name: String = r.req("name")?;
        let kind: String = r.req("kind")?;
        if (nu, ny) != (1, 1) && matches!(kind.as_str(), "pi" | "pid" | "state_feedback") {
            return Err(r.err(
                "kind",
                format!(
                    "kind \"{kind}\" is for one actuator and one measured output; this plant has {nu} and {ny}: use kind = \"ss\""
                ),
            ));
        }
        let kind = match kind.as_str() {
            "pi" | "pid" => BaselineKind::Pid {
                kp: r.req("kp")?,
                ki: r.opt("ki")?.unwrap_or(0.0),
                kd: r.opt("kd")?.unwrap_or(0.0),
            },
            "state_feedback" => BaselineKind::StateFeedback {
                state: read_gain_choice(&mut r, "poles", h)?,
                observer: read_gain_choice(&mut r, "observer_poles", h)?,
                integral: r.opt("integral")?.unwrap_or(true),
            },
            "ss" => {
                let a: Vec<Vec<f64>> = r.req("a")?;
                let n = a.len();
                if a.iter().any(|row| row.len() != n) {
                    return Err(r.err("a", "expected a square matrix"));
                }
                let b = read_matrix(&mut r, "b", n, ny, "entries (the order of a)")?;
                let c = read_matrix(&mut r, "c", nu, n, "entries (the order of a)")?;
                let d = read_matrix(&mut r, "d", nu, ny, "entries")?;
                StateSpace::new(DMatrix::from_fn(n, n, |i, j| a[i][j]), b, c, d)
                    .map(BaselineKind::StateSpace)
                    .map_err(|e| r.err("a", e.to_string()))?
            }
            k => {
                return Err(r.err(
                    "kind",
                    format!("expected \"pi\", \"pid\", \"state_feedback\" or \"ss\", got \"{k}\""),
                ));
            }
        };
        r.finish()?;
        out.push(BaselineSpec { name, kind });
    }
    Ok(out)
}

/// A `rows`×`cols` matrix written as rows of numbers; a plain list when
/// one of the sizes is 1 (a column for `cols == 1`, a row for `rows ==
/// 1`), a number when both are.
fn read_matrix(
    r: &mut Reader,
    key: &str,
    rows: usize,
    cols: usize,
    what: &str,
) -> Result<DMatrix<f64>, SpecError> {
    let v = r.raw(key).ok_or_else(|| r.err(key, "missing (required)"))?;
    let shape = || {
        if rows == 1 && cols == 1 {
            "a number".to_string()
        } else if rows == 1 || cols == 1 {
            format!("{} {what}", rows.max(cols))
        } else {
            format!("{rows} rows of {cols} numbers")
        }
    };
    if rows == 1
        && cols == 1
        && let Some(x) = super::reader::value_f64(v)
    {
        return Ok(DMatrix::from_element(1, 1, x));
    }
    if let Ok(flat) = Vec::<f64>::from_value(v)
        && (rows == 1 || cols == 1)
        && flat.len() == rows * cols
    {
        return Ok(if cols == 1 {
            DMatrix::from_column_slice(rows, 1, &flat)
        } else {
            DMatrix::from_row_slice(1, cols, &flat)
        });
    }
    match Vec::<Vec<f64>>::from_value(v) {
        Ok(m) if m.len() == rows && m.iter().all(|row| row.len() == cols) => {
            Ok(DMatrix::from_fn(rows, cols, |i, j| m[i][j]))
        }
        _ => Err(r.err(key, format!("expected {}", shape()))),
    }
}
