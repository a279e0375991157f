//! Step-response bounds as users write them (docs/conventions.md §4) and their
//! expansion into per-sample bound rows.

use super::plant::ChannelNames;

/// An (output, input) pair of the closed loop w -> z: output index into z
/// (the actuators u1..u_nu first), input index into w (d1..d_nu, then
/// n1..n_ny).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Pair {
    pub output: usize,
    pub input: usize,
}

impl Pair {
    /// `"d->y2"` given the channel names.
    pub fn label(&self, names: &ChannelNames) -> String {
        format!(
            "{}->{}",
            names.inputs[self.input], names.outputs[self.output]
        )
    }

    /// Parses `"d->u"`, `"n->y1"`, `"d2->y1"` against the channel names.
    pub fn parse(label: &str, names: &ChannelNames) -> Result<Self, String> {
        let (i, o) = label.split_once("->").ok_or_else(|| {
            format!(
                "expected a pair written INPUT->OUTPUT such as \"{}->{}\", got \"{label}\"",
                names.inputs[0], names.outputs[0]
            )
        })?;
        let input = names
            .inputs
            .iter()
            .position(|n| n == i.trim())
            .ok_or_else(|| {
                format!(
                    "unknown input `{}` (expected one of {})",
                    i.trim(),
                    names.inputs.join(", ")
                )
            })?;
        let output = names
            .outputs
            .iter()
            .position(|n| n == o.trim())
            .ok_or_else(|| {
                format!(
                    "unknown output `{}` (expected one of {})",
                    o.trim(),
                    names.outputs.join(", ")
                )
            })?;
        Ok(Self { output, input })
    }
}

/// A raw bound entry with the thesis B-struct semantics: at sample `t`,
/// an upper bound when `desired < bound`, otherwise a lower bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawBound {
    pub t: usize,
    pub bound: f64,
    pub desired: f64,
}

/// The settling part of a rejection bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settling {
    /// Seconds; the band starts at sample `floor(settle_time / h + 1e-9)`.
    pub settle_time: f64,
    /// Half-width of the steady band around the desired value.
    pub steady_error: f64,
}

/// The bound on one pair's step response, as the user writes it.
#[derive(Debug, Clone, PartialEq)]
pub enum BoundSpec {
    /// `{desired, upper, lower}` at every sample 0..N, either side optional
    /// (thesis `actionBounds`).
    Action {
        desired: f64,
        upper: Option<f64>,
        lower: Option<f64>,
    },
    /// `[desired - limit, desired + limit]` before the settle sample and
    /// `[desired - steady_error, desired + steady_error]` from it on
    /// (thesis `rejectBounds`).
    Reject {
        desired: f64,
        limit: f64,
        settling: Option<Settling>,
    },
    /// Explicit per-sample entries (thesis B-struct list).
    Samples(Vec<RawBound>),
    /// No step-response bound: a pair bounded only in frequency (a
    /// [`PeakBound`]), whose response is still reported. No rows.
    Free,
}

/// A peak bound on a pair (docs/conventions.md §10): `|H(e^{jwh})| <= peak` for w in
/// `band` (rad/s; None: [0, pi/h]). Larger is looser.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeakBound {
    pub peak: f64,
    pub band: Option<(f64, f64)>,
}

impl PeakBound {
    /// The band in rad/s, [0, pi/h] when not given.
    pub fn band_or_default(&self, sample_time: f64) -> (f64, f64) {
        self.band
            .unwrap_or((0.0, std::f64::consts::PI / sample_time))
    }

    /// Checks the bound: `peak` positive and finite; the band within
    /// [0, pi/h] (to 1e-12 relative) with lo <= hi. The issue's field is
    /// `peak` or `peak_band`.
    pub fn validate(&self, sample_time: f64) -> Result<(), BoundIssue> {
        let bad = |field, message: String| BoundIssue {
            field,
            message,
            invalid_spec: false,
        };
        if !(self.peak.is_finite() && self.peak > 0.0) {
            return Err(bad(
                "peak",
                format!("expected a positive finite number, got {}", self.peak),
            ));
        }
        if let Some((lo, hi)) = self.band {
            let nyq = std::f64::consts::PI / sample_time;
            let slack = 1e-12 * nyq;
            if !(lo.is_finite() && hi.is_finite()) || lo < -slack || hi > nyq + slack {
                return Err(bad(
                    "peak_band",
                    format!(
                        "expected [lo, hi] within [0, pi/h] = [0, {nyq}] rad/s, got [{lo}, {hi}]"
                    ),
                ));
            }
            if lo > hi {
                return Err(bad(
                    "peak_band",
                    format!("expected lo <= hi, got [{lo}, {hi}]"),
                ));
            }
        }
        Ok(())
    }
}

/// Default of the design field `frequencies` (F, docs/conventions.md §10).
pub const DEFAULT_FREQUENCIES: usize = 1000;
/// Default of the design field `polygon_sides` (p, docs/conventions.md §10).
pub const DEFAULT_POLYGON_SIDES: usize = 16;

/// The grid of every peak bound's rows (docs/conventions.md §10): F log-spaced
/// frequencies (and 0) and the p-gon's sides.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrequencyGrid {
    /// F >= 2.
    pub frequencies: usize,
    /// p >= 3.
    pub polygon_sides: usize,
}

impl Default for FrequencyGrid {
    fn default() -> Self {
        Self {
            frequencies: DEFAULT_FREQUENCIES,
            polygon_sides: DEFAULT_POLYGON_SIDES,
        }
    }
}

/// A numeric field of a bound an axis can set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoundField {
    Desired,
    Upper,
    Lower,
    Limit,
    SettleTime,
    SteadyError,
    /// The peak bound's M ([`PeakBound::peak`]).
    Peak,
}

impl BoundField {
    /// Every field, in the order errors list them.
    pub const ALL: [Self; 7] = [
        Self::Desired,
        Self::Upper,
        Self::Lower,
        Self::Limit,
        Self::SettleTime,
        Self::SteadyError,
        Self::Peak,
    ];

    /// `desired`, `upper`, ... as written in sweep files.
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|f| f.name() == s)
    }

    pub fn name(&self) -> &'static str {
        match self {
            Self::Desired => "desired",
            Self::Upper => "upper",
            Self::Lower => "lower",
            Self::Limit => "limit",
            Self::SettleTime => "settle_time",
            Self::SteadyError => "steady_error",
            Self::Peak => "peak",
        }
    }
}

impl BoundSpec {
    /// Whether the bound has `field` (a rejection bound without a steady
    /// band has no settle_time or steady_error; raw lists have none).
    pub fn has(&self, field: BoundField) -> bool {
        matches!(
            (self, field),
            (
                Self::Action { .. },
                BoundField::Desired | BoundField::Upper | BoundField::Lower
            ) | (Self::Reject { .. }, BoundField::Desired | BoundField::Limit)
                | (
                    Self::Reject {
                        settling: Some(_),
                        ..
                    },
                    BoundField::SettleTime | BoundField::SteadyError
                )
        )
    }

    /// Sets `field` to `v`; false (and nothing changed) when the bound has
    /// no such field.
    pub fn set(&mut self, field: BoundField, v: f64) -> bool {
        match (self, field) {
            (Self::Action { desired, .. } | Self::Reject { desired, .. }, BoundField::Desired) => {
                *desired = v
            }
            (Self::Action { upper, .. }, BoundField::Upper) => *upper = Some(v),
            (Self::Action { lower, .. }, BoundField::Lower) => *lower = Some(v),
            (Self::Reject { limit, .. }, BoundField::Limit) => *limit = v,
            (
                Self::Reject {
                    settling: Some(s), ..
                },
                BoundField::SettleTime,
            ) => s.settle_time = v,
            (
                Self::Reject {
                    settling: Some(s), ..
                },
                BoundField::SteadyError,
            ) => s.steady_error = v,
            _ => return false,
        }
        true
    }
}

/// Which side of the response a row bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Upper,
    Lower,
}

/// One bound at one sample: `s(k) <= bound` (upper) or `s(k) >= bound`
/// (lower), with the desired value d that gamma scales toward.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleBound {
    pub k: usize,
    pub side: Side,
    pub bound: f64,
    pub desired: f64,
}

impl SampleBound {
    /// The tightened bound `d + gamma (b - d)`.
    pub fn tightened(&self, gamma: f64) -> f64 {
        self.desired + gamma * (self.bound - self.desired)
    }
}

/// A pair's expanded bounds on samples 0..N.
#[derive(Debug, Clone, PartialEq)]
pub struct PairBounds {
    pub pair: Pair,
    /// Rows on samples 0..=N.
    pub rows: Vec<SampleBound>,
    /// The bounds in force at sample N (k set to N), used by the
    /// `final` and `held` steady-state modes.
    pub at_horizon: Vec<SampleBound>,
    /// The desired value at N (for reports), when the pair has one.
    pub desired: Option<f64>,
    /// Remarks for the report, e.g. a settle sample after the horizon.
    pub notes: Vec<String>,
}

/// Why a bound cannot be used; `field` names the field concerned.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundIssue {
    pub field: &'static str,
    pub message: String,
    /// True when the spec is well-formed but unsatisfiable by construction
    /// (desired value outside [lower, upper]): in a sweep this is the row
    /// status `invalid_spec`, for a base design an input error.
    pub invalid_spec: bool,
}

impl BoundSpec {
    /// Checks the spec: finite numbers, non-negative limit and steady error,
    /// non-negative settle time, raw samples within the horizon, and the
    /// desired value within [lower, upper].
    pub fn validate(&self, horizon: usize) -> Result<(), BoundIssue> {
        let bad = |field, message: String| BoundIssue {
            field,
            message,
            invalid_spec: false,
        };
        let finite = |field, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(bad(field, format!("must be a finite number, got {v}")))
            }
        };
        match self {
            Self::Action {
                desired,
                upper,
                lower,
            } => {
                finite("desired", *desired)?;
                if let Some(u) = upper {
                    finite("upper", *u)?;
                }
                if let Some(l) = lower {
                    finite("lower", *l)?;
                }
                if upper.is_none() && lower.is_none() {
                    return Err(bad(
                        "action",
                        "an action bound needs `upper`, `lower` or both".into(),
                    ));
                }
                if let Some(u) = upper
                    && *u < *desired
                {
                    return Err(BoundIssue {
                        field: "upper",
                        message: format!("desired value {desired} lies above the upper bound {u}"),
                        invalid_spec: true,
                    });
                }
                if let Some(l) = lower
                    && *l > *desired
                {
                    return Err(BoundIssue {
                        field: "lower",
                        message: format!("desired value {desired} lies below the lower bound {l}"),
                        invalid_spec: true,
                    });
                }
            }
            Self::Reject {
                desired,
                limit,
                settling,
            } => {
                finite("desired", *desired)?;
                finite("limit", *limit)?;
                if *limit < 0.0 {
                    return Err(bad("limit", format!("must be >= 0, got {limit}")));
                }
                if let Some(s) = settling {
                    finite("settle_time", s.settle_time)?;
                    finite("steady_error", s.steady_error)?;
                    if s.settle_time < 0.0 {
                        return Err(bad(
                            "settle_time",
                            format!("must be >= 0, got {}", s.settle_time),
                        ));
                    }
                    if s.steady_error < 0.0 {
                        return Err(bad(
                            "steady_error",
                            format!("must be >= 0, got {}", s.steady_error),
                        ));
                    }
                }
            }
            Self::Samples(list) => {
                if list.is_empty() {
                    return Err(bad("samples", "the list is empty".into()));
                }
                for e in list {
                    finite("bound", e.bound)?;
                    finite("desired", e.desired)?;
                    if e.t > horizon {
                        return Err(bad(
                            "t",
                            format!("sample {} lies beyond the horizon {horizon}", e.t),
                        ));
                    }
                }
            }
            Self::Free => {}
        }
        Ok(())
    }

    /// A settle time at which the steady band starts after the horizon N
    /// (settle sample `floor(T_s / h) > N`, docs/conventions.md §4): the
    /// design could not promise what the bound asks (the band would never
    /// be enforced), so it is an invalid design (`invalid_spec`), not an
    /// LP without its band.
    pub fn validate_settling(&self, horizon: usize, sample_time: f64) -> Result<(), BoundIssue> {
        if let Self::Reject {
            settling: Some(s), ..
        } = self
        {
            let ks = settle_sample(s.settle_time, sample_time);
            if ks > horizon {
                return Err(BoundIssue {
                    field: "settle_time",
                    message: format!(
                        "settle time {} s is sample {ks} at sample time {sample_time} s, \
                         after the horizon {horizon}: its steady band would never be \
                         enforced (raise design.horizon or lower the settle time)",
                        s.settle_time
                    ),
                    invalid_spec: true,
                });
            }
        }
        Ok(())
    }

    /// Expands to rows on samples 0..=horizon (call [`validate`] first).
    ///
    /// [`validate`]: BoundSpec::validate
    pub fn expand(&self, pair: Pair, horizon: usize, sample_time: f64) -> PairBounds {
        let mut rows = Vec::new();
        let mut notes = Vec::new();
        let push = |rows: &mut Vec<SampleBound>, k, side, bound, desired| {
            rows.push(SampleBound {
                k,
                side,
                bound,
                desired,
            })
        };
        let desired;
        match self {
            Self::Action {
                desired: d,
                upper,
                lower,
            } => {
                desired = Some(*d);
                for k in 0..=horizon {
                    if let Some(u) = upper {
                        push(&mut rows, k, Side::Upper, *u, *d);
                    }
                    if let Some(l) = lower {
                        push(&mut rows, k, Side::Lower, *l, *d);
                    }
                }
            }
            Self::Reject {
                desired: d,
                limit,
                settling,
            } => {
                desired = Some(*d);
                let band_start = settling.map(|s| settle_sample(s.settle_time, sample_time));
                if let (Some(s), Some(ks)) = (settling, band_start)
                    && ks > horizon
                {
                    notes.push(format!(
                        "settle time {} s starts the steady band at sample {ks}, after the horizon {horizon}: no band",
                        s.settle_time
                    ));
                }
                for k in 0..=horizon {
                    let half = match (settling, band_start) {
                        (Some(s), Some(ks)) if k >= ks => s.steady_error,
                        _ => *limit,
                    };
                    push(&mut rows, k, Side::Upper, d + half, *d);
                    push(&mut rows, k, Side::Lower, d - half, *d);
                }
            }
            Self::Samples(list) => {
                desired = list
                    .iter()
                    .filter(|e| e.t == horizon)
                    .map(|e| e.desired)
                    .next();
                for e in list {
                    let side = if e.desired < e.bound {
                        Side::Upper
                    } else {
                        Side::Lower
                    };
                    push(&mut rows, e.t, side, e.bound, e.desired);
                }
                rows.sort_by_key(|r| (r.k, r.side == Side::Lower));
            }
            Self::Free => desired = None,
        }
        let at_horizon = rows.iter().filter(|r| r.k == horizon).copied().collect();
        PairBounds {
            pair,
            rows,
            at_horizon,
            desired,
            notes,
        }
    }
}

/// The first sample of the steady band: `floor(t_s / h + 1e-9)` (docs/conventions.md §4).
pub fn settle_sample(settle_time: f64, sample_time: f64) -> usize {
    (settle_time / sample_time + 1e-9).floor().max(0.0) as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names() -> ChannelNames {
        ChannelNames::rejection(1, 1, &["y2".into(), "y1".into()])
    }

    #[test]
    fn pair_labels_round_trip() {
        let p = Pair::parse("n->y2", &names()).unwrap();
        assert_eq!(
            p,
            Pair {
                output: 1,
                input: 1
            }
        );
        assert_eq!(p.label(&names()), "n->y2");
        assert!(
            Pair::parse("x->u", &names())
                .unwrap_err()
                .contains("unknown input")
        );
        assert!(Pair::parse("d->y3", &names()).unwrap_err().contains("y3"));
        assert!(Pair::parse("du", &names()).is_err());
    }

    /// Two actuators and two measurements: numbered names, and the
    /// single-channel names are no longer valid.
    #[test]
    fn numbered_pair_names() {
        let names = ChannelNames::rejection(2, 2, &["y1".into(), "y2".into()]);
        assert_eq!(names.inputs, vec!["d1", "d2", "n1", "n2"]);
        assert_eq!(names.outputs, vec!["u1", "u2", "y1", "y2"]);
        let p = Pair::parse("n2->u1", &names).unwrap();
        assert_eq!(
            p,
            Pair {
                output: 0,
                input: 3
            }
        );
        assert_eq!(p.label(&names), "n2->u1");
        assert!(Pair::parse("d->u", &names).unwrap_err().contains("d1, d2"));
        assert!(Pair::parse("d3->y1", &names).is_err());
        assert!(Pair::parse("d1->u3", &names).is_err());
    }

    #[test]
    fn settle_sample_is_robust_to_rounding() {
        // 0.8 / 0.05 = 15.999999999999998 in floating point
        assert_eq!(settle_sample(0.8, 0.05), 16);
        assert_eq!(settle_sample(25.0, 1.0), 25);
        assert_eq!(settle_sample(0.34, 0.05), 6);
    }

    #[test]
    fn reject_expansion_thesis_mass_spring() {
        let b = BoundSpec::Reject {
            desired: -1.0,
            limit: 3.0,
            settling: Some(Settling {
                settle_time: 0.8,
                steady_error: 0.01,
            }),
        };
        let pb = b.expand(
            Pair {
                output: 1,
                input: 1,
            },
            19,
            0.05,
        );
        assert_eq!(pb.rows.len(), 40);
        let at = |k: usize, side| {
            pb.rows
                .iter()
                .find(|r| r.k == k && r.side == side)
                .unwrap()
                .bound
        };
        assert_eq!(at(15, Side::Upper), 2.0);
        assert_eq!(at(15, Side::Lower), -4.0);
        assert!((at(16, Side::Upper) - -0.99).abs() < 1e-15);
        assert!((at(19, Side::Lower) - -1.01).abs() < 1e-15);
        assert_eq!(pb.at_horizon.len(), 2);
        assert!(pb.notes.is_empty());
        // a band after the horizon is no band, and the report says so
        let late = BoundSpec::Reject {
            desired: 0.0,
            limit: 3.0,
            settling: Some(Settling {
                settle_time: 2.0,
                steady_error: 0.01,
            }),
        }
        .expand(
            Pair {
                output: 1,
                input: 0,
            },
            19,
            0.05,
        );
        assert!(late.rows.iter().all(|r| r.bound.abs() == 3.0));
        assert_eq!(late.notes.len(), 1);
    }

    #[test]
    fn action_validation_flags_desired_outside() {
        let ok = BoundSpec::Action {
            desired: 1.0,
            upper: Some(2.0),
            lower: None,
        };
        assert!(ok.validate(49).is_ok());
        assert_eq!(
            ok.expand(
                Pair {
                    output: 0,
                    input: 0
                },
                49,
                1.0
            )
            .rows
            .len(),
            50
        );
        let bad = BoundSpec::Action {
            desired: 1.0,
            upper: Some(0.8),
            lower: Some(-0.8),
        };
        let e = bad.validate(49).unwrap_err();
        assert!(e.invalid_spec);
        assert_eq!(e.field, "upper");
    }

    #[test]
    fn raw_samples_use_getbounds_rule() {
        let b = BoundSpec::Samples(vec![
            RawBound {
                t: 1,
                bound: 2.0,
                desired: 0.0,
            },
            RawBound {
                t: 1,
                bound: 1.0,
                desired: 1.0,
            },
            RawBound {
                t: 0,
                bound: -1.0,
                desired: 0.0,
            },
        ]);
        assert!(b.validate(4).is_ok());
        assert!(b.validate(0).is_err());
        let pb = b.expand(
            Pair {
                output: 0,
                input: 0,
            },
            4,
            1.0,
        );
        assert_eq!(pb.rows[0].side, Side::Lower);
        assert_eq!(pb.rows[1].side, Side::Upper);
        // desired == bound: a lower bound (hard row), as getBounds does
        assert_eq!(pb.rows[2].side, Side::Lower);
        assert!(pb.at_horizon.is_empty());
    }
}
