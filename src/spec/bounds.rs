//! `[bounds]`: one action, rejection or per-sample bound per pair.

use super::SpecError;
use super::reader::{Reader, expected};
use crate::core::bounds::{BoundSpec, RawBound, Settling};

pub(crate) fn read_bound(r: &mut Reader) -> Result<BoundSpec, SpecError> {
    let kinds: Vec<&str> = ["action", "reject", "samples"]
        .into_iter()
        .filter(|k| r.table.contains_key(*k))
        .collect();
    if kinds.len() != 1 {
        return Err(SpecError::new(
            r.file,
            r.path.clone(),
            "expected exactly one of `action`, `reject` or `samples`",
        ));
    }
    match kinds[0] {
        "action" => {
            let mut a = r.table("action")?;
            let b = BoundSpec::Action {
                desired: a.req("desired")?,
                upper: a.opt("upper")?,
                lower: a.opt("lower")?,
            };
            a.finish()?;
            Ok(b)
        }
        "reject" => {
            let mut a = r.table("reject")?;
            let desired = a.req("desired")?;
            let limit = a.req("limit")?;
            let st: Option<f64> = a.opt("settle_time")?;
            let se: Option<f64> = a.opt("steady_error")?;
            // a misspelt key is named before the missing one it stands for
            a.finish()?;
            let settling = match (st, se) {
                (Some(settle_time), Some(steady_error)) => Some(Settling {
                    settle_time,
                    steady_error,
                }),
                (None, None) => None,
                (Some(_), None) => {
                    return Err(a.err("steady_error", "missing: settle_time needs steady_error"));
                }
                (None, Some(_)) => {
                    return Err(a.err("settle_time", "missing: steady_error needs settle_time"));
                }
            };
            Ok(BoundSpec::Reject {
                desired,
                limit,
                settling,
            })
        }
        _ => {
            let key = r.path_of("samples");
            let v = r.raw("samples").expect("checked above");
            let list = v.as_array().ok_or_else(|| {
                SpecError::new(
                    r.file,
                    key.clone(),
                    expected("an array of { t, bound, desired }", v),
                )
            })?;
            let mut out = Vec::new();
            for (i, e) in list.iter().enumerate() {
                let ek = format!("{key}[{i}]");
                let t = e.as_table().ok_or_else(|| {
                    SpecError::new(
                        r.file,
                        ek.clone(),
                        expected("a table { t, bound, desired }", e),
                    )
                })?;
                let mut er = Reader::new(r.file, &ek, t);
                out.push(RawBound {
                    t: er.req("t")?,
                    bound: er.req("bound")?,
                    desired: er.req("desired")?,
                });
                er.finish()?;
            }
            Ok(BoundSpec::Samples(out))
        }
    }
}

pub(crate) fn kind_key(b: &BoundSpec) -> &'static str {
    match b {
        BoundSpec::Action { .. } => "action",
        BoundSpec::Reject { .. } => "reject",
        BoundSpec::Samples(_) => "samples",
        // a pair bounded by its peak alone: no step bound to name
        BoundSpec::Free => "",
    }
}
