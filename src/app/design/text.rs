//! The terminal summary of a design (`qsweep design`'s printed lines).

use super::*;

impl DesignOutcome {
    /// "then minimized the peak of n->y1: 6.7699 -> 1.9774 with every bound
    /// still met" and the margins before and after, and the like.
    pub(super) fn then_line(&self) -> String {
        let Some(t) = &self.result.then else {
            return String::new();
        };
        let pairs = self.then_pair_labels();
        let what = format!("the peak of {}", pairs.join(", "));
        let Some(value) = t.peak else {
            return format!(
                "  then ({what}): the second LP {}; the first LP's controller is kept\n",
                t.status.as_str()
            );
        };
        // a cap of 1 (plus its room) keeps every bound
        let kept = if t.cap <= 1.0 + 2.0 * CAP_ROOM {
            "every bound still met".to_string()
        } else {
            format!("gamma <= {:.6}", t.cap)
        };
        let mut s = format!(
            "  then minimized {what}: {} -> {value:.4} with {kept} ({} rounds, {} of {} rows)\n",
            self.first_stage_peak()
                .map_or("?".into(), |v| format!("{v:.4}")),
            t.rounds,
            t.rows,
            t.full_rows
        );
        if let (Some(a), Some((b, _))) = (&self.first_margins, &self.margins) {
            let f = |v: Option<f64>, d: usize| v.map_or("inf".into(), |v| format!("{v:.d$}"));
            s += &if a.loop_at_a_time {
                format!(
                    "    margins of the first LP's controller -> this one: ms {:.2} -> {:.2}, gm {} -> {}, pm {} -> {} deg\n",
                    a.ms,
                    b.ms,
                    f(a.gm, 2),
                    f(b.gm, 2),
                    f(a.pm, 1),
                    f(b.pm, 1)
                )
            } else {
                format!(
                    "    margins of the first LP's controller -> this one: ms {:.2} -> {:.2}, mt {:.2} -> {:.2}\n",
                    a.ms, b.ms, a.mt, b.mt
                )
            };
        }
        s
    }

    /// "WARNING: a fragile loop (ms 12.9900 > 2, ...)" with its remedies,
    /// when the loop misses a shippable margin (docs/conventions.md §9).
    pub(super) fn fragile_line(&self) -> String {
        let Some((m, _)) = &self.margins else {
            return String::new();
        };
        let missed = fragility(m.ms, m.gm, m.pm);
        if missed.is_empty() {
            return String::new();
        }
        let names = self.names();
        let s_pair = crate::spec::then::ThenMinimize::SensitivityPeak
            .pairs(self.spec.plant.actuators(), &self.spec.plant.measured)
            .first()
            .map_or("n->y".into(), |p| p.label(&names));
        let robust = self
            .result
            .then
            .as_ref()
            .is_some_and(|t| t.status == SolveStatus::Solved);
        let remedy = if robust {
            format!(
                "this is already the most robust controller of this Q order within the bounds: loosen them, raise the order, or bound the peak (`peak = M` in the \"{s_pair}\" bound) to trade speed for robustness"
            )
        } else {
            format!(
                "bound the peak (`peak = M` in the \"{s_pair}\" bound), or let the second stage minimize it (then_minimize = \"peak\")"
            )
        };
        format!(
            "  WARNING: a fragile loop ({}; a loop one would ship has ms <= 2, gm >= 2, pm >= 30 deg): {remedy}\n",
            missed.join(", ")
        )
    }

    /// A few lines for the terminal.
    pub fn human_summary(&self) -> String {
        let r = &self.result;
        let names = self.names();
        let mut s = String::new();
        let gamma = r
            .gamma
            .map(|g| format!(", gamma = {g:.6}"))
            .unwrap_or_default();
        let verdict = match (r.status, r.feasible) {
            (SolveStatus::Solved, true) => " (bounds met)",
            (SolveStatus::Solved, false) => " (bounds NOT met: gamma > 1)",
            _ => "",
        };
        s += &format!("{}: {}{gamma}{verdict}\n", self.spec.name, r.status);
        if let Some(src) = &self.source {
            let values: Vec<String> = src
                .values
                .iter()
                .map(|(k, v)| format!("{k} = {}", fmt_num(*v)))
                .collect();
            let row_gamma = src
                .gamma
                .map(|g| format!(", gamma = {g:.6}"))
                .unwrap_or_default();
            s += &format!(
                "  {} of {} ({}): {}{row_gamma}\n",
                src.row,
                src.run_dir,
                values.join(", "),
                src.status
            );
        }
        let stab = match &self.spec.stabilizer {
            StabilizerKind::Place { .. } => "pole placement".to_string(),
            k => k.name().to_string(),
        };
        s += &format!(
            "  N = {} (samples 0..{}), m = {}, steady_state = {}, stabilizer = {stab}, LP {} rows x {} variables, {} iterations\n",
            self.point.horizon,
            self.point.horizon,
            self.point.q_order,
            self.point.steady_state.name(),
            r.lp_rows,
            r.lp_variables,
            r.iterations
        );
        if let Some((p, i)) = &r.invalid {
            s += &format!("  invalid spec: {}: {}\n", p.label(&names), i.message);
        }
        if r.status == SolveStatus::Solved {
            s += &match (r.gamma, r.gamma_lower) {
                (Some(g), Some(lo)) => format!(
                    "  certificate: gamma within {:.1e} (relative) of a proven lower bound (exact dual feasibility, docs/conventions.md §7)\n",
                    certificate_width(g, lo)
                ),
                _ => "  certificate: no proven lower bound reached; gamma accepted on the dual-residual estimate (docs/conventions.md §7)\n".to_string(),
            };
        }
        if let Some(g) = self.gamma_limit {
            let m = self.point.steady_state.limit_order(self.point.horizon);
            s += &format!(
                "  gamma_limit = {g:.6} (m* = {m}: {}; proven, within {:.1e} of the m* LP's gamma)\n",
                if self.point.peaks.is_empty() {
                    "no controller of any order does better"
                } else {
                    "with peak bounds an upper bound of the limit"
                },
                self.limit_width.unwrap_or(f64::NAN)
            );
        } else if !self.spec.gamma_limit {
            s += "  gamma_limit: not computed (design.gamma_limit = false)\n";
        }
        if !r.pairs.is_empty() {
            let b: Vec<String> = r.binding().iter().map(|p| p.label(&names)).collect();
            s += &format!(
                "  binding pairs: {}\n",
                if b.is_empty() {
                    "none".into()
                } else {
                    b.join(", ")
                }
            );
        }
        for n in &r.notes {
            s += &format!("  note: {n}\n");
        }
        for (name, b) in &self.baselines {
            s += &format!(
                "  baseline {name}: {}\n",
                match (b.stable, b.gamma_equivalent) {
                    (false, _) => format!("UNSTABLE closed loop (|z|max = {:.6})", b.pole_max),
                    (true, Some(g)) => format!(
                        "stable, gamma-equivalent {g:.6}{}",
                        r.gamma
                            .map(|o| format!(" (optimized: {o:.6})"))
                            .unwrap_or_default()
                    ),
                    (true, None) => "stable, violates a hard bound".to_string(),
                }
            );
        }
        if let Some(v) = &self.verification {
            let ny = self.prep.plant.ny;
            s += &format!(
                "  controller order {} (n = {} + {}m = {}); closed loop |z|max = {:.6} ({})\n",
                v.controller.order(),
                self.prep.plant.order(),
                if ny == 1 {
                    String::new()
                } else {
                    format!("ny {ny} x ")
                },
                self.point.q_order,
                v.poles.max_modulus,
                if v.poles.max_modulus < 1.0 {
                    "stable"
                } else {
                    "UNSTABLE"
                }
            );
            if let Some((m, direct)) = &self.margins {
                s += &format!(
                    "  margins: {} (from the plant and controller directly: within {:.1e})\n",
                    margins_text(m),
                    m.difference(direct)
                );
            }
            s += &self.fragile_line();
            s += &self.then_line();
            s += &self.reduction_line();
            s += &self.tail_line(v);
        }
        s
    }
    /// "simulation vs LP prediction: ...; tail to sample K: stays in the
    /// bounds in force at N" and the like.
    fn tail_line(&self, v: &Verification) -> String {
        let r = &self.result;
        let names = self.names();
        let mut s = String::new();
        s += &format!(
            "  simulation vs LP prediction: max |error| = {:.1e}; tail to sample {}: {}\n",
            v.max_prediction_error,
            v.samples - 1,
            if v.tail_ok {
                "stays in the bounds in force at N".to_string()
            } else {
                let worst: Vec<String> = v
                    .tails
                    .iter()
                    .filter(|t| t.tail_max_violation > 1e-6)
                    .map(|t| format!("{} by {:.3}", t.pair.label(&names), t.tail_max_violation))
                    .collect();
                // the bounds as written (gamma = 1), not the LP's
                // envelope at gamma: a design with gamma > 1 misses them
                let relative = match r.gamma {
                    Some(g) if g > 1.0 => {
                        format!("; as written, gamma = 1: the LP's envelope here is gamma = {g:.4}")
                    }
                    _ => String::new(),
                };
                format!(
                    "LEAVES the bounds in force at N ({}{relative})",
                    worst.join(", ")
                )
            }
        );
        s
    }

    /// "controller order 12 -> 9 still meets the bounds (gamma-equivalent
    /// 0.71)" and the like.
    pub(super) fn reduction_line(&self) -> String {
        let d = match &self.reduction {
            None => return String::new(),
            Some(Err(e)) => return format!("  reduction failed: {e}\n"),
            Some(Ok(d)) => d,
        };
        let r = &d.reduction;
        let ge = r
            .reduced_gamma
            .map(|g| format!("{g:.6}"))
            .unwrap_or_else(|| "inf".into());
        let tol = fmt_num(100.0 * self.spec.reduce_tolerance);
        // a design that misses its bounds (threshold (1 + tol) gamma) can
        // still get a reduced controller that meets them
        let what = match r.reduced_gamma {
            Some(g) if g <= 1.0 + crate::core::design::FEASIBILITY_TOL => {
                "still meets the bounds".to_string()
            }
            _ => format!("stays within {tol}% of the optimum, the bounds not met"),
        };
        if r.reduced_order < r.full_order {
            format!(
                "  controller order {} -> {} {what} (gamma-equivalent {ge}; {} unstable or slow modes kept)\n",
                r.full_order,
                r.reduced_order,
                r.unstable_order()
            )
        } else {
            format!(
                "  controller order {}: no lower order meets the reduction criterion (tried {} .. {})\n",
                r.full_order,
                r.unstable_order(),
                r.full_order.saturating_sub(1)
            )
        }
    }
}

/// "ms 1.73 at 0.362 rad/s, mt 1.17, gm 2.91 at 0.464 rad/s, pm 50.5 deg
/// at 0.208 rad/s".
pub fn margins_text(m: &Margins) -> String {
    let at = |w: Option<f64>| w.map(|w| format!(" at {w:.4} rad/s")).unwrap_or_default();
    if !m.loop_at_a_time {
        return format!(
            "ms {:.4}{} (sm {:.4}), mt {:.4}{} (largest singular values of S_o, T_o; no loop-at-a-time gm, pm)",
            m.ms,
            at(Some(m.ms_omega)),
            m.sm(),
            m.mt,
            at(Some(m.mt_omega)),
        );
    }
    format!(
        "ms {:.4}{} (sm {:.4}), mt {:.4}, gm {}{}, pm {}{}",
        m.ms,
        at(Some(m.ms_omega)),
        m.sm(),
        m.mt,
        m.gm.map(|g| format!("{g:.4}")).unwrap_or("inf".into()),
        at(m.gm_omega),
        m.pm.map(|p| format!("{p:.2} deg")).unwrap_or("inf".into()),
        at(m.pm_omega)
    )
}
