//! frontier.svg: the frontier value (e.g. the smallest feasible settling
//! time) against one axis, one line per value of another, one panel per
//! combination of the rest; the limit of performance (frontier.csv's
//! `limit_value`: the smallest value with gamma at m* <= 1) drawn as the
//! line no controller of any order can beat; combinations infeasible in
//! range marked as such.

use super::PlotError;
use super::svg::{AxisLabels, Panel, Stroke, Svg, legend, nice_range, tick_label};
use crate::records::frontier::FrontierSchema;
use crate::records::table::{Table, distinct};

/// `--x` and `--series` of `qsweep plot` (None: the defaults).
#[derive(Debug, Clone, Default)]
pub struct FrontierOptions {
    pub x: Option<String>,
    /// An axis name, or "none" for one line per panel.
    pub series: Option<String>,
}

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
}

/// The frontier figure's data, by panel.
#[derive(Debug, Clone)]
pub struct FrontierFigure {
    pub value_axis: String,
    pub x_axis: String,
    pub series_axis: Option<String>,
    pub panel_axes: Vec<String>,
    panels: Vec<(Vec<f64>, Vec<Line>)>,
    /// Whether the table has a limit frontier (a `limit_value` in some row).
    has_limit: bool,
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
                    if let Some(lc) = limit_col {
                        limit.push((xv, ft.num(r, lc)));
                    }
                }
                lines.push(Line {
                    series_value: sv,
                    points,
                    limit,
                });
            }
            panels.push((fixed, lines));
        }
        Ok(Self {
            value_axis,
            x_axis: others[x].clone(),
            series_axis: series.map(|s| others[s].clone()),
            panel_axes: panel_idx.iter().map(|k| others[*k].clone()).collect(),
            panels,
            // (empty throughout under design.gamma_limit = false)
            has_limit: limit_col
                .is_some_and(|c| (0..ft.rows.len()).any(|r| ft.num(r, c).is_some())),
        })
    }

    /// Number of panels drawn.
    pub fn panel_count(&self) -> usize {
        self.panels.len()
    }

    /// The SVG document.
    pub fn render(&self) -> String {
        let cols = self.panels.len().clamp(1, 3);
        let rows = self.panels.len().div_ceil(cols);
        let (pw, ph, left, top, gx, gy, right) = (330.0, 220.0, 75.0, 66.0, 80.0, 80.0, 220.0);
        let width = left + cols as f64 * (pw + gx) - gx + right;
        let height = top + rows as f64 * (ph + gy) - gy + 55.0;
        let mut svg = Svg::new(width, height);
        let title = format!(
            "Frontier: smallest feasible {} against {}{}",
            self.value_axis,
            self.x_axis,
            self.series_axis
                .as_ref()
                .map(|s| format!(", one line per {s}"))
                .unwrap_or_default()
        );
        svg.text(left, 24.0, &title, 14.0, "start", "figure-title");
        svg.text(
            left,
            42.0,
            if self.has_limit {
                "dashed black: the limit of performance (smallest value with gamma at m* <= 1): no controller of any order does better"
            } else {
                "no limit line: no row of this frontier.csv has a limit_value (design.gamma_limit = false, none in range, or an older file)"
            },
            11.0,
            "start",
            "figure-subtitle");
        // common ranges
        let all_x: Vec<f64> = self
            .panels
            .iter()
            .flat_map(|(_, ls)| ls.iter().flat_map(|l| l.points.iter().map(|p| p.0)))
            .collect();
        let all_v: Vec<f64> = self
            .panels
            .iter()
            .flat_map(|(_, ls)| {
                ls.iter().flat_map(|l| {
                    l.points
                        .iter()
                        .filter_map(|p| p.1)
                        .chain(l.limit.iter().filter_map(|p| p.1))
                })
            })
            .collect();
        let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
        let max = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (x0, x1, xt) = padded(min(&all_x), max(&all_x), 6);
        let (y0, y1, yt) = padded(min(&all_v), max(&all_v), 5);
        // a band above the data for the infeasible markers, one row per series
        let n_series = self.panels.first().map_or(1, |(_, ls)| ls.len()).max(1);
        let band_px = 6.0 + 7.0 * n_series as f64;
        let y1 = y1 + (y1 - y0) * band_px / (ph - band_px);
        let series_values: Vec<Option<f64>> = self
            .panels
            .first()
            .map(|(_, ls)| ls.iter().map(|l| l.series_value).collect())
            .unwrap_or_default();
        let color = |sv: Option<f64>| {
            let i = series_values.iter().position(|s| *s == sv).unwrap_or(0);
            PALETTE[i % PALETTE.len()]
        };
        for (pi, (fixed, lines)) in self.panels.iter().enumerate() {
            let (c, r) = (pi % cols, pi / cols);
            let px0 = left + c as f64 * (pw + gx);
            let py0 = top + r as f64 * (ph + gy);
            let panel = Panel::new(px0, py0, pw, ph, (x0, x1), (y0, y1));
            let fixed_label: Vec<String> = self
                .panel_axes
                .iter()
                .zip(fixed)
                .map(|(a, v)| format!("{a} = {}", tick_label(*v)))
                .collect();
            svg.open_group("panel", &[("data-fixed", fixed_label.join(", "))]);
            panel.draw_axes(
                &mut svg,
                &AxisLabels {
                    title: &fixed_label.join(", "),
                    x_label: &self.x_axis,
                    y_label: &self.value_axis,
                    x_ticks: &xt,
                    y_ticks: &yt,
                    x_log: false,
                },
                Stroke::solid("#444", 1.0),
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
                    color(l.series_value),
                    (py0 + 6.0 + 7.0 * row as f64, y1),
                );
            }
            draw_limits(&mut svg, &panel, lines);
            svg.close_group();
        }
        let lx = left + cols as f64 * (pw + gx) - gx + 24.0;
        let labels: Vec<String> = series_values
            .iter()
            .map(|sv| match (sv, &self.series_axis) {
                (Some(v), Some(a)) => format!("{a} = {}", tick_label(*v)),
                _ => "frontier".into(),
            })
            .collect();
        let mut entries: Vec<(Stroke, &str)> = series_values
            .iter()
            .zip(&labels)
            .map(|(sv, l)| (Stroke::solid(color(*sv), 1.8), l.as_str()))
            .collect();
        if self.has_limit {
            entries.push((Stroke::dashed("#000", 1.6, "7 4"), "limit (m = m*)"));
        }
        legend(&mut svg, lx, top + 8.0, &entries);
        let yy = top + 8.0 + 14.0 * entries.len() as f64;
        svg.cross(lx + 11.0, yy, 4.0, "#444", "legend-marker", "");
        svg.text(
            lx + 28.0,
            yy + 3.5,
            "infeasible in range (at the top)",
            10.0,
            "start",
            "legend-text",
        );
        svg.finish(&title)
    }

    /// One series of a panel: its frontier as polylines with a point per
    /// value, and a cross at `marker_y` (its row of the band above the
    /// data, `y1` the band's value) where it is infeasible in range.
    fn draw_series(
        &self,
        svg: &mut Svg,
        panel: &Panel,
        l: &Line,
        col: &str,
        (marker_y, y1): (f64, f64),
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
        for run in runs(&l.points) {
            let pts: Vec<(f64, f64)> = run.iter().map(|(x, v)| panel.at(*x, *v)).collect();
            svg.polyline(&pts, Stroke::solid(col, 1.8), "frontier", "");
        }
        for &(x, v) in &l.points {
            match v {
                Some(v) => {
                    let (a, b) = panel.at(x, v);
                    svg.circle(
                        a,
                        b,
                        3.0,
                        col,
                        "point",
                        &format!("data-x=\"{x}\" data-value=\"{v}\""),
                    );
                }
                None => {
                    let (a, _) = panel.at(x, y1);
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
}

/// The limit lines of a panel's series (each distinct one once), dashed.
fn draw_limits(svg: &mut Svg, panel: &Panel, lines: &[Line]) {
    let mut drawn_limits: Vec<Vec<(f64, Option<f64>)>> = Vec::new();
    for l in lines {
        if l.limit.iter().any(|p| p.1.is_some()) && !drawn_limits.contains(&l.limit) {
            for run in runs(&l.limit) {
                let pts: Vec<(f64, f64)> = run.iter().map(|(x, v)| panel.at(*x, *v)).collect();
                svg.polyline(&pts, Stroke::dashed("#000", 1.6, "7 4"), "limit", "");
            }
            drawn_limits.push(l.limit.clone());
        }
    }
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

/// Consecutive points with a value, as separate runs.
fn runs(points: &[(f64, Option<f64>)]) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut cur = Vec::new();
    for &(x, v) in points {
        match v {
            Some(v) => cur.push((x, v)),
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
