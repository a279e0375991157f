//! `[[baseline]]`: classical controllers evaluated on the same bounds.

use nalgebra::DMatrix;
use toml::Value;

use super::plant::read_poles;
use super::reader::{Reader, expected};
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

pub(crate) fn read_baselines(
    file: &str,
    v: &Value,
    h: f64,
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
                let b: Vec<f64> = r.req("b")?;
                let c: Vec<f64> = r.req("c")?;
                let d: f64 = r.req("d")?;
                if b.len() != n || c.len() != n {
                    return Err(r.err(
                        "b",
                        format!("expected b and c of {n} entries (the order of a)"),
                    ));
                }
                StateSpace::new(
                    DMatrix::from_fn(n, n, |i, j| a[i][j]),
                    DMatrix::from_column_slice(n, 1, &b),
                    DMatrix::from_row_slice(1, n, &c),
                    DMatrix::from_element(1, 1, d),
                )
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
