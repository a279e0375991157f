//! frontier.svg: the frontier value (e.g. the smallest feasible settling
//! time) against one axis, one line per value of another, one panel per
//! combination of the rest; the limit of performance (frontier.csv's
//! `limit_value`: the smallest value with gamma at m* <= 1) drawn as the
//! line no controller of any order can beat; combinations infeasible in
//! range marked as such.

use super::PlotError;
use super::svg::{
    AxisLabels, Panel, Stroke, Svg, legend, nice_range, tick_label, title_block, title_block_end,
};
use crate::core::margins::SHIPPABLE_MS;
use crate::records::format::axis_label;
use crate::records::frontier::{FrontierSchema, ROBUST_COLUMN};
use crate::records::table::{Table, distinct};

/// `--x` and `--series` of `qsweep plot` (None: the defaults), and the
/// axes' units.
#[derive(Debug, Clone, Default)]
pub struct FrontierOptions {
    pub x: Option<String>,
    /// An axis name, or "none" for one line per panel.
    pub series: Option<String>,
    /// Axis name -> unit (run.json's `units`), shown as `name [unit]`.
    pub units: std::collections::BTreeMap<String, String>,
    /// The limit line is an upper bound of the limit (gamma at m* with
    /// peak bounds: run.json's `gamma_limit` label), not the limit.
    pub limit_is_upper_bound: bool,
    /// `[frontier] peak = M` (run.json's `frontier_peak`): the M of the
    /// robust frontier's dotted lines.
    pub robust_peak: Option<f64>,
}

/// A series' colour: the palette's, by its position among the series.
fn series_color(series_values: &[Option<f64>], sv: Option<f64>) -> &'static str {
    let i = series_values.iter().position(|s| *s == sv).unwrap_or(0);
    PALETTE[i % PALETTE.len()]
}

/// A series' line width: the first widest, each next 0.5 px thinner down
/// to 1.5 px, so that coinciding lines show as nested strokes instead of
/// hiding each other.
fn series_width(series_values: &[Option<f64>], sv: Option<f64>) -> f64 {
    let i = series_values.iter().position(|s| *s == sv).unwrap_or(0);
    1.5 + 0.5 * series_values.len().saturating_sub(1 + i) as f64
}

/// The legend's entry for the infeasible markers.
const INFEASIBLE_LEGEND: &str = "infeasible in range (above the panel)";

/// Most panels a frontier figure draws.
pub const MAX_PANELS: usize = 36;

const PALETTE: [&str; 10] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf",
    "#bcbd22", "#7f7f7f",
];

/// One drawn frontier line.
#[derive(Debug, Clone)]
struct Line {
    series_value: Option<f64>,
    /// (x, frontier value or None when infeasible in range)
    points: Vec<(f64, Option<f64>)>,
    /// (x, the limit frontier's value, None when there is none)
    limit: Vec<(f64, Option<f64>)>,
    /// The ms of each point's design (None: no margins in the table).
    ms: Vec<Option<f64>>,
    /// (x, the robust frontier's value) with `[frontier] peak`.
    robust: Vec<(f64, Option<f64>)>,
}

/// The legend's entries for the two point styles.
const ROBUST_LEGEND: &str = "ms <= 2 (a loop one would ship)";
const FRAGILE_LEGEND: &str = "ms > 2: fragile (or no ms)";

/// The frontier figure's data, by panel.
#[derive(Debug, Clone)]
pub struct FrontierFigure {
    pub value_axis: String,
    pub x_axis: String,
    pub series_axis: Option<String>,
    pub panel_axes: Vec<String>,
    panels: Vec<(Vec<f64>, Vec<Line>)>,
    /// Whether the table has a limit frontier (a `limit_value` in some
    /// row; empty throughout under design.gamma_limit = false).
    has_limit: bool,
    /// [`FrontierOptions::limit_is_upper_bound`].
    limit_is_upper_bound: bool,
    /// The table has a `robust_value` column, and its M.
    robust: Option<Option<f64>>,
    /// Why there is no limit line, read from the table (the subtitle).
    no_limit_reason: &'static str,
    /// The x axis' values (sorted), and whether the step after each is a
    /// value the grid leaves out ([`omitted_steps`]): no line crosses it.
    x_values: Vec<f64>,
    gap_after: Vec<bool>,
    /// x drawn on a log scale (positive values spanning a factor of 10 or more).
    x_log: bool,
    units: std::collections::BTreeMap<String, String>,
}

impl FrontierFigure {
    /// Reads frontier.csv's layout (`<other axes>,<value axis>[,settle_sample],gamma,...`)
    /// and chooses the axes; the limit line is its `limit_value` column.
    pub fn new(ft: &Table, opts: &FrontierOptions) -> Result<Self, PlotError> {
        let schema = FrontierSchema::from_header(&ft.header).ok_or_else(|| PlotError::Input {
            file: ft.file.clone(),
            message: "expected the columns of a frontier.csv: <axes>,<frontier value>,gamma,..."
                .into(),
        })?;
        let vi = schema.value_column();
        let verdict = ft.need("verdict")?;
        let value_axis = schema.pushed.clone();
        let others: Vec<String> = schema.others.clone();
        if others.is_empty() {
            return Err(PlotError::Input {
                file: ft.file.clone(),
                message: "the frontier has no other axis to plot against".into(),
            });
        }
        let (x, series) = choose_axes(&others, opts)?;
        let panel_idx: Vec<usize> = (0..others.len())
            .filter(|k| *k != x && Some(*k) != series)
            .collect();
        let col_values = |c: usize| distinct((0..ft.rows.len()).filter_map(|r| ft.num(r, c)));
        let panel_values: Vec<Vec<f64>> = panel_idx.iter().map(|&c| col_values(c)).collect();
        let n_panels: usize = panel_values.iter().map(Vec::len).product();
        if n_panels > MAX_PANELS {
            return Err(PlotError::Option {
                option: "--x/--series".into(),
                message: format!(
                    "{n_panels} panels (one per combination of {}): more than {MAX_PANELS}; choose other axes",
                    panel_idx
                        .iter()
                        .map(|k| others[*k].as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            });
        }
        let limit_col = ft.col("limit_value");
        let ms_col = ft.col("ms");
        let robust_col = ft.col(ROBUST_COLUMN);
        let series_values = series.map(col_values).unwrap_or_default();
        let x_values = {
            let mut v = col_values(x);
            v.sort_by(f64::total_cmp);
            v
        };
        let mut panels = Vec::new();
        for p in 0..n_panels.max(1) {
            let mut rest = p;
            let mut fixed = vec![0.0; panel_idx.len()];
            for k in (0..panel_idx.len()).rev() {
                let vals = &panel_values[k];
                fixed[k] = vals[rest % vals.len()];
                rest /= vals.len();
            }
            let mut lines = Vec::new();
            let svals: Vec<Option<f64>> = if series.is_some() {
                series_values.iter().map(|v| Some(*v)).collect()
            } else {
                vec![None]
            };
            for sv in svals {
                let mut points = Vec::new();
                let mut limit = Vec::new();
                let mut ms = Vec::new();
                let mut robust = Vec::new();
                for &xv in &x_values {
                    let row = (0..ft.rows.len()).find(|&r| {
                        ft.num(r, x) == Some(xv)
                            && series.is_none_or(|s| ft.num(r, s) == sv)
                            && panel_idx
                                .iter()
                                .zip(&fixed)
                                .all(|(c, f)| ft.num(r, *c) == Some(*f))
                    });
                    let Some(r) = row else { continue };
                    let v = if ft.rows[r][verdict] == "infeasible_in_range" {
                        None
                    } else {
                        ft.num(r, vi)
                    };
                    points.push((xv, v));
                    ms.push(ms_col.and_then(|c| ft.num(r, c)));
                    if let Some(c) = robust_col {
                        robust.push((xv, ft.num(r, c)));
                    }
                    if let Some(lc) = limit_col {
                        limit.push((xv, ft.num(r, lc)));
                    }
                }
                lines.push(Line {
                    series_value: sv,
                    points,
                    limit,
                    ms,
                    robust,
                });
            }
            panels.push((fixed, lines));
        }
        let x_log = x_values.first().is_some_and(|lo| *lo > 0.0)
            && x_values
                .last()
                .zip(x_values.first())
                .is_some_and(|(hi, lo)| hi / lo >= 10.0);
        let plotted: Vec<f64> = x_values
            .iter()
            .map(|v| if x_log { v.log10() } else { *v })
            .collect();
        Ok(Self {
            gap_after: omitted_steps(&plotted),
            x_values,
            x_log,
            units: opts.units.clone(),
            value_axis,
            x_axis: others[x].clone(),
            series_axis: series.map(|s| others[s].clone()),
            panel_axes: panel_idx.iter().map(|k| others[*k].clone()).collect(),
            panels,
            has_limit: limit_col
                .is_some_and(|c| (0..ft.rows.len()).any(|r| ft.num(r, c).is_some())),
            limit_is_upper_bound: opts.limit_is_upper_bound,
            robust: schema.robust.then_some(opts.robust_peak),
            no_limit_reason: no_limit_reason(ft, &schema.pushed),
        })
    }

    /// Number of panels drawn.
    pub fn panel_count(&self) -> usize {
        self.panels.len()
    }

    /// x as plotted (log10 on a log scale).
    fn px(&self, x: f64) -> f64 {
        if self.x_log { x.log10() } else { x }
    }

    /// Whether a line may join the grid values `a` < `b`: they are
    /// neighbours on the x axis and no omitted value lies between them.
    fn joined(&self, a: f64, b: f64) -> bool {
        let i = self.x_values.iter().position(|v| *v == a);
        i.is_some_and(|i| self.x_values.get(i + 1) == Some(&b) && !self.gap_after[i])
    }

    /// Whether some series is infeasible in range somewhere.
    fn has_infeasible(&self) -> bool {
        self.panels
            .iter()
            .any(|(_, ls)| ls.iter().any(|l| l.points.iter().any(|p| p.1.is_none())))
    }

    /// The SVG document.
    pub fn render(&self) -> String {
        let cols = self.panels.len().clamp(1, 3);
        let rows = self.panels.len().div_ceil(cols);
        let (pw, ph, left, gx, gy) = (330.0, 220.0, 75.0, 80.0, 80.0);
        // the legend's column: its longest entry at 10 px, after the 28 px sample
        let longest = self
            .panels
            .first()
            .map_or(0, |(_, ls)| {
                ls.iter()
                    .filter_map(|l| l.series_value)
                    .map(|v| {
                        self.series_axis.as_deref().unwrap_or("").len() + 3 + tick_label(v).len()
                    })
                    .max()
                    .unwrap_or(0)
            })
            .max(INFEASIBLE_LEGEND.len())
            .max(ROBUST_LEGEND.len())
            .max(FRAGILE_LEGEND.len());
        let right = 24.0 + 28.0 + longest as f64 * super::svg::CHAR_WIDTH * 10.0 + 12.0;
        let width = left + cols as f64 * (pw + gx) - gx + right;
        let value_label = axis_label(&self.value_axis, &self.units);
        let x_label = axis_label(&self.x_axis, &self.units);
        let title = format!(
            "Frontier: smallest feasible {value_label} against {x_label}{}",
            self.series_axis
                .as_ref()
                .map(|s| format!(", one line per {s}"))
                .unwrap_or_default()
        );
        let subtitle = if self.has_limit && self.limit_is_upper_bound {
            "dashed black: smallest value with gamma at m* <= 1, peak bounds included: an upper bound of the limit (with peak bounds no finite Q order is exact), not a line no controller can beat"
        } else if self.has_limit {
            "dashed black: the limit of performance (smallest value with gamma at m* <= 1, proven): no controller of any order does better"
        } else {
            self.no_limit_reason
        };
        // the title block is laid out first: its height sets the panels' top
        let top = title_block_end(width - left - 10.0, &title, subtitle) + 24.0;
        let height = top + rows as f64 * (ph + gy) - gy + 55.0;
        let mut svg = Svg::new(width, height);
        title_block(&mut svg, left, width - left - 10.0, &title, subtitle);
        // common ranges
        let all_x: Vec<f64> = self.x_values.iter().map(|x| self.px(*x)).collect();
        let all_v: Vec<f64> = self
            .panels
            .iter()
            .flat_map(|(_, ls)| {
                ls.iter().flat_map(|l| {
                    l.points
                        .iter()
                        .filter_map(|p| p.1)
                        .chain(l.limit.iter().filter_map(|p| p.1))
                        .chain(l.robust.iter().filter_map(|p| p.1))
                })
            })
            .collect();
        let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
        let max = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (x0, x1, xt) = if self.x_log {
            log_padded(min(&all_x), max(&all_x))
        } else {
            padded(min(&all_x), max(&all_x), 6)
        };
        let (y0, y1, yt) = padded(min(&all_v), max(&all_v), 5);
        // a band above each panel's frame for the infeasible markers, one
        // row per series: outside the data area
        let n_series = self.panels.first().map_or(1, |(_, ls)| ls.len()).max(1);
        let band_px = if self.has_infeasible() {
            6.0 + 7.0 * n_series as f64
        } else {
            0.0
        };
        let series_values: Vec<Option<f64>> = self
            .panels
            .first()
            .map(|(_, ls)| ls.iter().map(|l| l.series_value).collect())
            .unwrap_or_default();
        let color = |sv: Option<f64>| series_color(&series_values, sv);
        for (pi, (fixed, lines)) in self.panels.iter().enumerate() {
            let (c, r) = (pi % cols, pi / cols);
            let px0 = left + c as f64 * (pw + gx);
            let py0 = top + r as f64 * (ph + gy);
            let panel = Panel::new(px0, py0 + band_px, pw, ph - band_px, (x0, x1), (y0, y1));
            let fixed_label: Vec<String> = self
                .panel_axes
                .iter()
                .zip(fixed)
                .map(|(a, v)| format!("{} = {}", a, tick_label(*v)))
                .collect();
            svg.open_group("panel", &[("data-fixed", fixed_label.join(", "))]);
            panel.draw_axes(
                &mut svg,
                &AxisLabels {
                    title: "",
                    x_label: &x_label,
                    y_label: &value_label,
                    x_ticks: &xt,
                    y_ticks: &yt,
                    x_log: self.x_log,
                },
                Stroke::solid("#444", 1.0),
            );
            svg.text(
                px0 + pw / 2.0,
                py0 - 7.0,
                &fixed_label.join(", "),
                12.0,
                "middle",
                "panel-title",
            );
            for l in lines {
                let row = series_values
                    .iter()
                    .position(|s| *s == l.series_value)
                    .unwrap_or(0);
                self.draw_series(
                    &mut svg,
                    &panel,
                    l,
                    (
                        color(l.series_value),
                        series_width(&series_values, l.series_value),
                    ),
                    py0 + 5.0 + 7.0 * row as f64,
                );
            }
            self.draw_limits(&mut svg, &panel, lines);
            svg.close_group();
        }
        let lx = left + cols as f64 * (pw + gx) - gx + 24.0;
        self.draw_legend(&mut svg, (lx, top + 8.0), &series_values, band_px > 0.0);
        svg.finish(&title)
    }

    /// The legend at (lx, y): a line per drawn series, the limit line, and
    /// the infeasible marker when `markers` are drawn.
    fn draw_legend(
        &self,
        svg: &mut Svg,
        (lx, y): (f64, f64),
        series_values: &[Option<f64>],
        markers: bool,
    ) {
        // legend entries only for what is drawn
        let drawn = |sv: Option<f64>| {
            self.panels.iter().any(|(_, ls)| {
                ls.iter()
                    .any(|l| l.series_value == sv && !l.points.is_empty())
            })
        };
        let labels: Vec<(Option<f64>, String)> = series_values
            .iter()
            .filter(|sv| drawn(**sv))
            .map(|sv| {
                let label = match (sv, &self.series_axis) {
                    (Some(v), Some(a)) => format!("{a} = {}", tick_label(*v)),
                    _ => "frontier".into(),
                };
                (*sv, label)
            })
            .collect();
        let mut entries: Vec<(Stroke, &str)> = labels
            .iter()
            .map(|(sv, l)| {
                (
                    Stroke::solid(
                        series_color(series_values, *sv),
                        series_width(series_values, *sv),
                    ),
                    l.as_str(),
                )
            })
            .collect();
        if self.has_limit {
            entries.push((Stroke::dashed("#000", 1.6, "7 4"), "limit (m = m*)"));
        }
        let robust_label = self
            .robust
            .map(|m| format!("dotted: with |S| <= {}", m.map_or("M".into(), tick_label)));
        if let Some(label) = &robust_label {
            entries.push((Stroke::dashed("#444", 1.8, "2 3"), label.as_str()));
        }
        legend(svg, lx, y, &entries);
        let mut yy = y + 14.0 * entries.len() as f64;
        for (robust, text) in [(true, ROBUST_LEGEND), (false, FRAGILE_LEGEND)] {
            if robust {
                svg.circle(lx + 11.0, yy, 3.0, "#444", "legend-marker", "");
            } else {
                svg.ring(lx + 11.0, yy, 3.0, "#444", "legend-marker", "");
            }
            svg.text(lx + 28.0, yy + 3.5, text, 10.0, "start", "legend-text");
            yy += 14.0;
        }
        if markers {
            svg.cross(lx + 11.0, yy, 4.0, "#444", "legend-marker", "");
            svg.text(
                lx + 28.0,
                yy + 3.5,
                INFEASIBLE_LEGEND,
                10.0,
                "start",
                "legend-text",
            );
        }
    }

    /// A polyline through each run of points a line may join
    /// ([`FrontierFigure::joined`]).
    fn draw_runs(
        &self,
        svg: &mut Svg,
        panel: &Panel,
        points: &[(f64, Option<f64>)],
        stroke: Stroke,
        class: &str,
    ) {
        for run in runs(points, &|a, b| self.joined(a, b)) {
            let pts: Vec<(f64, f64)> = run.iter().map(|(x, v)| panel.at(self.px(*x), *v)).collect();
            svg.polyline(&pts, stroke, class, "");
        }
    }

    /// One series of a panel: its frontier as polylines with a point per
    /// value, and a cross at pixel row `marker_y` of the band above the
    /// frame where it is infeasible in range.
    fn draw_series(
        &self,
        svg: &mut Svg,
        panel: &Panel,
        l: &Line,
        (col, width): (&str, f64),
        marker_y: f64,
    ) {
        let series_attr = l
            .series_value
            .map(|v| {
                format!(
                    "{}={}",
                    self.series_axis.as_deref().unwrap_or(""),
                    tick_label(v)
                )
            })
            .unwrap_or_default();
        svg.open_group("series", &[("data-series", series_attr)]);
        self.draw_runs(svg, panel, &l.points, Stroke::solid(col, width), "frontier");
        self.draw_runs(
            svg,
            panel,
            &l.robust,
            Stroke::dashed(col, 1.8, "2 3"),
            "robust",
        );
        for (&(x, v), ms) in l.points.iter().zip(&l.ms) {
            match v {
                Some(v) => {
                    let (a, b) = panel.at(self.px(x), v);
                    let ms_attr = ms.map(|m| format!(" data-ms=\"{m}\"")).unwrap_or_default();
                    let extra = format!("data-x=\"{x}\" data-value=\"{v}\"{ms_attr}");
                    // filled: a design one would ship; hollow: fragile
                    if ms.is_some_and(|m| m <= SHIPPABLE_MS) {
                        svg.circle(a, b, 3.0, col, "point robust", &extra);
                    } else {
                        svg.ring(a, b, 3.0, col, "point fragile", &extra);
                    }
                }
                None => {
                    let (a, _) = panel.at(self.px(x), 0.0);
                    svg.cross(
                        a,
                        marker_y,
                        3.0,
                        col,
                        "infeasible",
                        &format!("data-x=\"{x}\""),
                    );
                }
            }
        }
        svg.close_group();
    }

    /// The limit lines of a panel's series (each distinct one once), dashed.
    fn draw_limits(&self, svg: &mut Svg, panel: &Panel, lines: &[Line]) {
        let mut drawn_limits: Vec<Vec<(f64, Option<f64>)>> = Vec::new();
        for l in lines {
            if l.limit.iter().any(|p| p.1.is_some()) && !drawn_limits.contains(&l.limit) {
                self.draw_runs(
                    svg,
                    panel,
                    &l.limit,
                    Stroke::dashed("#000", 1.6, "7 4"),
                    "limit",
                );
                drawn_limits.push(l.limit.clone());
            }
        }
    }
}

/// Why a frontier.csv has no limit line, from its own columns: no m* LPs
/// (every `gamma_limit` empty), a Q-order frontier (m* is an order
/// itself), or no combination whose gamma at m* reaches 1 in the range.
fn no_limit_reason(ft: &Table, pushed: &str) -> &'static str {
    let any_limit = ft
        .col("gamma_limit")
        .is_some_and(|c| (0..ft.rows.len()).any(|r| ft.num(r, c).is_some()));
    if pushed == "q_order" {
        "no limit line: the frontier pushes q_order, and the limit is an order of its own (m*, in gamma_limit)"
    } else if !any_limit {
        "no limit line: no m* LPs were solved (design.gamma_limit = false)"
    } else {
        "no limit line: in no combination does gamma at m* reach 1 within the range: no controller of any order meets the bounds there"
    }
}

/// The frontier figure's x axis and series axis among the other axes:
/// `--x` and `--series` where given, else actuator_limit (or the first
/// axis that is not q_order) against one line per q_order.
fn choose_axes(
    others: &[String],
    opts: &FrontierOptions,
) -> Result<(usize, Option<usize>), PlotError> {
    let pick = |opt: &str, name: &str| -> Result<usize, PlotError> {
        others
            .iter()
            .position(|o| o == name)
            .ok_or_else(|| PlotError::Option {
                option: opt.into(),
                message: format!(
                    "expected one of {} (the frontier's other axes), got \"{name}\"",
                    others.join(", ")
                ),
            })
    };
    let x = match &opts.x {
        Some(n) => pick("--x", n)?,
        None => others
            .iter()
            .position(|o| o == "actuator_limit")
            .or_else(|| others.iter().position(|o| o != "q_order"))
            .unwrap_or(0),
    };
    let series = match opts.series.as_deref() {
        Some("none") => None,
        Some(n) => {
            let s = pick("--series", n)?;
            if s == x {
                return Err(PlotError::Option {
                    option: "--series".into(),
                    message: format!("\"{n}\" is already the x axis"),
                });
            }
            Some(s)
        }
        None => others
            .iter()
            .position(|o| o == "q_order")
            .filter(|s| *s != x)
            .or_else(|| (0..others.len()).find(|k| *k != x)),
    };
    Ok((x, series))
}

/// A data range padded by 4 % on each side, with the nice ticks inside it.
fn padded(lo: f64, hi: f64, target: usize) -> (f64, f64, Vec<f64>) {
    let (nlo, nhi, ticks) = nice_range(lo, hi, target);
    let (lo, hi) = if lo.is_finite() && hi.is_finite() && hi > lo {
        (lo, hi)
    } else {
        (nlo, nhi)
    };
    let pad = 0.04 * (hi - lo);
    let (lo, hi) = (lo - pad, hi + pad);
    let ticks = ticks.into_iter().filter(|t| *t >= lo && *t <= hi).collect();
    (lo, hi, ticks)
}

/// Decades of a log10 range, padded by 4 %, with ticks at 1, 2 and 5 times
/// each power of ten inside it (in log10 units).
fn log_padded(lo: f64, hi: f64) -> (f64, f64, Vec<f64>) {
    let pad = 0.04 * (hi - lo).max(0.1);
    let (lo, hi) = (lo - pad, hi + pad);
    let mut ticks = Vec::new();
    for e in lo.floor() as i32..=hi.ceil() as i32 {
        for f in [1.0f64, 2.0, 5.0] {
            let t = (f * 10f64.powi(e)).log10();
            if t >= lo && t <= hi {
                ticks.push(t);
            }
        }
    }
    (lo, hi, ticks)
}

/// Which steps of a sorted list of (plotted) values skip a value the grid
/// leaves out: a step over 1.5 times both of its neighbours, or, where
/// every other step is the same, a step of about twice it or more.
/// (0.3, 0.35, 0.4, 0.45, 0.55, 0.6): the step 0.45 -> 0.55 skips 0.5.
pub fn omitted_steps(xs: &[f64]) -> Vec<bool> {
    let steps: Vec<f64> = xs.windows(2).map(|w| w[1] - w[0]).collect();
    (0..steps.len())
        .map(|i| {
            let s = steps[i];
            let (prev, next) = (
                i.checked_sub(1).map(|k| steps[k]),
                steps.get(i + 1).copied(),
            );
            if let (Some(p), Some(n)) = (prev, next) {
                return s > 1.5 * p.max(n);
            }
            let others: Vec<f64> = (0..steps.len())
                .filter(|k| *k != i)
                .map(|k| steps[k])
                .collect();
            let uniform = others.len() >= 2
                && others
                    .iter()
                    .all(|o| (o - others[0]).abs() <= 1e-6 * others[0].abs());
            uniform && s >= 1.9 * others[0]
        })
        .collect()
}

/// Consecutive points with a value that `joined` lets a line connect, as
/// separate runs.
fn runs(points: &[(f64, Option<f64>)], joined: &dyn Fn(f64, f64) -> bool) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    for &(x, v) in points {
        match v {
            Some(v) => {
                if let Some(&(px, _)) = cur.last()
                    && !joined(px, x)
                {
                    out.push(std::mem::take(&mut cur));
                }
                cur.push((x, v));
            }
            None => {
                if !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
            }
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_over_an_omitted_value_is_found_and_uneven_grids_are_not_cut() {
        let split = [0.3, 0.35, 0.4, 0.45, 0.55, 0.6, 0.65, 0.7];
        let gaps = omitted_steps(&split);
        assert_eq!(gaps.iter().filter(|g| **g).count(), 1);
        assert!(gaps[3], "0.45 -> 0.55");
        for uneven in [
            &[1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0][..],
            &[2.0, 4.0, 8.0],
            &[5.0, 10.0, 20.0, 40.0],
        ] {
            assert!(omitted_steps(uneven).iter().all(|g| !g), "{uneven:?}");
        }
        // an omitted last-but-one value of an even grid
        assert_eq!(
            omitted_steps(&[1.0, 2.0, 3.0, 5.0]),
            vec![false, false, true]
        );
    }

    #[test]
    fn runs_break_at_infeasible_points_and_at_gaps() {
        let pts = [
            (1.0, Some(1.0)),
            (2.0, Some(2.0)),
            (3.0, None),
            (4.0, Some(4.0)),
            (6.0, Some(6.0)),
        ];
        let joined = |a: f64, b: f64| b - a < 1.5;
        let r = runs(&pts, &joined);
        assert_eq!(
            r,
            vec![
                vec![(1.0, 1.0), (2.0, 2.0)],
                vec![(4.0, 4.0)],
                vec![(6.0, 6.0)]
            ]
        );
    }
}
