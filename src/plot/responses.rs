//! responses.svg: one panel per (output, input) pair, like the thesis's
//! Figure 3-4 — the step response, the user's bounds, the tightened bounds
//! d + gamma (b - d), the desired value, the horizon N marked, the tail
//! beyond N drawn lighter, binding pairs highlighted.
//!
//! The figure is drawn from responses.csv (and the few numbers of
//! summary.json), so `qsweep design` and `qsweep plot` share one path.

use super::PlotError;
use super::svg::{
    AxisLabels, Panel, Stroke, Svg, legend, nice_range, title_block, title_block_end,
};
use crate::records::table::TableStream;

/// One pair's signals, sample by sample.
#[derive(Debug, Clone)]
pub struct PairSeries {
    /// "input->output", e.g. "d->y2".
    pub label: String,
    pub response: Vec<f64>,
    pub lower: Vec<Option<f64>>,
    pub upper: Vec<Option<f64>>,
    pub desired: Vec<Option<f64>>,
    pub lower_tight: Vec<Option<f64>>,
    pub upper_tight: Vec<Option<f64>>,
    pub binding: bool,
}

impl PairSeries {
    fn input(&self) -> &str {
        self.label.split("->").next().unwrap_or("")
    }
    fn output(&self) -> &str {
        self.label.split("->").nth(1).unwrap_or("")
    }
}

/// A responses figure.
#[derive(Debug, Clone)]
pub struct ResponsesFigure {
    pub title: String,
    /// Sample times (seconds).
    pub time: Vec<f64>,
    /// The horizon N (samples 0..N are in the LP).
    pub horizon: usize,
    pub pairs: Vec<PairSeries>,
    /// What the tightened bounds were scaled with ("gamma" for a design,
    /// "gamma-equivalent" for a baseline).
    pub gamma_name: String,
    /// A second controller's responses drawn over the first (the reduced
    /// controller's, `qsweep design`), per pair of [`Self::pairs`].
    pub overlay: Option<Overlay>,
    /// Magnitudes on the unit circle (|S|, |T|, from frequency.csv), drawn
    /// in a panel below the responses.
    pub magnitudes: Option<Magnitudes>,
}

/// Frequency-response magnitudes against frequency.
#[derive(Debug, Clone)]
pub struct Magnitudes {
    /// rad/s, ascending, positive.
    pub omega: Vec<f64>,
    /// (name, |H| per frequency).
    pub curves: Vec<(String, Vec<f64>)>,
    /// Peak bounds (docs/conventions.md §10): (the curve bounded, M per frequency,
    /// NaN outside its band), from the columns `peak:PAIR`.
    pub bounds: Vec<(String, Vec<f64>)>,
    /// The loop gain L = P C per frequency (re, im), from the columns
    /// `L.re`, `L.im` (one actuator and one measurement): the Nyquist panel.
    pub loop_gain: Vec<(f64, f64)>,
    /// Several actuators or measurements: S and T are the largest
    /// singular values of S_o and T_o = I - S_o (docs/conventions.md §11).
    pub several_loops: bool,
}

/// Responses of another controller on the same pairs and samples.
#[derive(Debug, Clone)]
pub struct Overlay {
    /// Its legend entry.
    pub label: String,
    /// `[pair index][k]`, NaN where it has no value.
    pub responses: Vec<Vec<f64>>,
}

/// Suffixes of a pair's columns in responses.csv.
const SUFFIXES: [&str; 5] = [
    ".lower",
    ".upper",
    ".desired",
    ".lower_tight",
    ".upper_tight",
];

impl ResponsesFigure {
    /// Reads responses.csv (`sample,time,<pair>,<pair>.lower,...`);
    /// `binding` lists the binding pairs' labels. `source` names the file
    /// in errors.
    pub fn from_csv(
        bytes: &[u8],
        source: &str,
        title: String,
        horizon: usize,
        binding: &[String],
        gamma_name: &str,
    ) -> Result<Self, PlotError> {
        let err = |m: String| PlotError::Input {
            file: source.to_string(),
            message: m,
        };
        let mut rd = TableStream::from_bytes(bytes, source)?;
        let header = rd.header.clone();
        if header.len() < 2 || header[0] != "sample" || header[1] != "time" {
            return Err(err("expected the columns sample,time,<pair>,...".into()));
        }
        let col = |name: &str| header.iter().position(|h| h == name);
        let labels: Vec<String> = header[2..]
            .iter()
            .filter(|h| h.contains("->") && !h.contains('.'))
            .cloned()
            .collect();
        if labels.is_empty() {
            return Err(err("no response columns (<input>-><output>)".into()));
        }
        let mut idx = Vec::new();
        for l in &labels {
            let mut cols = vec![col(l).expect("label column")];
            for s in SUFFIXES {
                cols.push(
                    col(&format!("{l}{s}")).ok_or_else(|| err(format!("missing column {l}{s}")))?,
                );
            }
            idx.push(cols);
        }
        let mut time = Vec::new();
        let mut pairs: Vec<PairSeries> = labels
            .iter()
            .map(|l| PairSeries {
                label: l.clone(),
                response: Vec::new(),
                lower: Vec::new(),
                upper: Vec::new(),
                desired: Vec::new(),
                lower_tight: Vec::new(),
                upper_tight: Vec::new(),
                binding: binding.contains(l),
            })
            .collect();
        for (row, rec) in rd.records().enumerate() {
            let rec = rec?;
            let num = |c: usize| -> Result<Option<f64>, PlotError> {
                let s = rec.get(c).unwrap_or("");
                if s.is_empty() {
                    return Ok(None);
                }
                s.parse::<f64>().map(Some).map_err(|_| {
                    err(format!(
                        "row {}, column {}: expected a number, got \"{s}\"",
                        row + 2,
                        header[c]
                    ))
                })
            };
            time.push(num(1)?.ok_or_else(|| err(format!("row {}: empty time", row + 2)))?);
            for (p, cols) in pairs.iter_mut().zip(&idx) {
                p.response.push(num(cols[0])?.unwrap_or(f64::NAN));
                p.lower.push(num(cols[1])?);
                p.upper.push(num(cols[2])?);
                p.desired.push(num(cols[3])?);
                p.lower_tight.push(num(cols[4])?);
                p.upper_tight.push(num(cols[5])?);
            }
        }
        if time.is_empty() {
            return Err(err("no samples".into()));
        }
        Ok(Self {
            title,
            time,
            horizon,
            pairs,
            gamma_name: gamma_name.to_string(),
            overlay: None,
            magnitudes: None,
        })
    }

    /// Adds the magnitude panel from a frequency.csv (`omega` in rad/s,
    /// then one column of magnitudes per curve; `L.re`, `L.im` add the
    /// Nyquist panel). `several_loops`: the design has several actuators
    /// or measurements.
    pub fn with_magnitudes(
        mut self,
        bytes: &[u8],
        source: &str,
        several_loops: bool,
    ) -> Result<Self, PlotError> {
        let err = |m: String| PlotError::Input {
            file: source.to_string(),
            message: m,
        };
        let mut rd = TableStream::from_bytes(bytes, source)?;
        let header = rd.header.clone();
        if header.first().map(String::as_str) != Some("omega") || header.len() < 2 {
            return Err(err("expected the columns omega,<curve>,...".into()));
        }
        let mut omega = Vec::new();
        let mut curves: Vec<(String, Vec<f64>)> = header[1..]
            .iter()
            .map(|h| (h.clone(), Vec::new()))
            .collect();
        for (row, rec) in rd.records().enumerate() {
            let rec = rec?;
            let num = |c: usize| -> Result<f64, PlotError> {
                rec.get(c)
                    .and_then(|v| v.parse::<f64>().ok())
                    .ok_or_else(|| {
                        err(format!(
                            "row {}, column {}: expected a number",
                            row + 2,
                            header[c]
                        ))
                    })
            };
            omega.push(num(0)?);
            for (k, c) in curves.iter_mut().enumerate() {
                c.1.push(num(k + 1)?);
            }
        }
        if omega.len() < 2 || omega.iter().any(|w| *w <= 0.0) {
            return Err(err("expected at least two positive frequencies".into()));
        }
        let (parts, curves): (Vec<_>, Vec<_>) = curves
            .into_iter()
            .partition(|(n, _)| n == "L.re" || n == "L.im");
        let part = |name: &str| parts.iter().find(|(n, _)| n == name).map(|(_, v)| v);
        let loop_gain = match (part("L.re"), part("L.im")) {
            (Some(re), Some(im)) => re.iter().copied().zip(im.iter().copied()).collect(),
            _ => Vec::new(),
        };
        let (bounds, curves): (Vec<_>, Vec<_>) = curves
            .into_iter()
            .partition(|(n, _)| n.starts_with("peak:"));
        let bounds = bounds
            .into_iter()
            .map(|(n, v)| (n["peak:".len()..].to_string(), v))
            .collect();
        self.magnitudes = Some(Magnitudes {
            omega,
            curves,
            bounds,
            loop_gain,
            several_loops,
        });
        Ok(self)
    }

    /// The magnitude panel: log frequency, dB; its legend at `legend_x`.
    fn magnitude_panel(
        &self,
        svg: &mut Svg,
        m: &Magnitudes,
        rect: (f64, f64, f64, f64),
        legend_x: f64,
    ) {
        let (x, y, w, h) = rect;
        let lx: Vec<f64> = m.omega.iter().map(|v| v.log10()).collect();
        let (x0, x1) = (lx[0], lx[lx.len() - 1]);
        let db = |v: f64| 20.0 * v.max(1e-12).log10();
        let all: Vec<f64> = m
            .curves
            .iter()
            .chain(&m.bounds)
            .flat_map(|c| c.1.iter().filter(|v| v.is_finite()).map(|v| db(*v)))
            .filter(|v| v.is_finite())
            .collect();
        let lo = all.iter().copied().fold(f64::INFINITY, f64::min).max(-80.0);
        let hi = all.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (y0, y1, yt) = nice_range(lo, hi.max(lo + 1.0), 5);
        let xt: Vec<f64> = (x0.ceil() as i64..=x1.floor() as i64)
            .map(|k| k as f64)
            .collect();
        let panel = Panel::new(x, y, w, h, (x0, x1), (y0, y1));
        svg.open_group("magnitude-panel", &[]);
        panel.draw_axes(
            svg,
            &AxisLabels {
                title: &format!(
                    "{}{}",
                    if m.several_loops {
                        "largest singular value on the unit circle (S: of S_o, the noises -> the measured outputs; T: of I - S_o)"
                    } else {
                        "magnitude on the unit circle (S = n -> measured output, T = 1 - S)"
                    },
                    if m.bounds.is_empty() { "" } else { "; dashed: peak bounds" }
                ),
                x_label: "frequency [rad/s]",
                y_label: "dB",
                x_ticks: &xt,
                y_ticks: &yt,
                x_log: true,
            },
            Stroke::solid("#444", 1.0),
        );
        svg.raw(&format!(
            "<clipPath id=\"clipmag\"><rect x=\"{x}\" y=\"{y}\" width=\"{w}\" height=\"{h}\"/></clipPath>\n"
        ));
        svg.open_group("plot-area", &[("clip-path", "url(#clipmag)".to_string())]);
        let zero = panel.at(x0, 0.0).1;
        svg.line(
            x,
            zero,
            x + w,
            zero,
            Stroke::dashed(DESIRED, 1.0, "2 3"),
            "zero-db",
        );
        // a curve's finite points in dB (a bound is NaN outside its band)
        let points = |vals: &[f64]| -> Vec<(f64, f64)> {
            lx.iter()
                .zip(vals)
                .filter(|(_, v)| v.is_finite())
                .map(|(a, v)| panel.at(*a, db(*v)))
                .collect()
        };
        for (k, (name, vals)) in m.curves.iter().enumerate() {
            let color = MAGNITUDE[k % MAGNITUDE.len()];
            svg.polyline(
                &points(vals),
                Stroke::solid(color, 1.6),
                "magnitude",
                &format!("data-curve=\"{name}\""),
            );
        }
        let color_of = |name: &str| {
            let k = m.curves.iter().position(|c| c.0 == name).unwrap_or(0);
            MAGNITUDE[k % MAGNITUDE.len()]
        };
        for (name, vals) in &m.bounds {
            svg.polyline(
                &points(vals),
                Stroke::dashed(color_of(name), 1.4, "6 3"),
                "peak-bound",
                &format!("data-curve=\"{name}\""),
            );
        }
        svg.close_group();
        let bound_names: Vec<String> = m
            .bounds
            .iter()
            .map(|(n, _)| format!("peak bound on {n}"))
            .collect();
        let entries: Vec<(Stroke, &str)> =
            m.curves
                .iter()
                .enumerate()
                .map(|(k, (name, _))| {
                    (
                        Stroke::solid(MAGNITUDE[k % MAGNITUDE.len()], 1.6),
                        name.as_str(),
                    )
                })
                .chain(m.bounds.iter().zip(&bound_names).map(|((n, _), label)| {
                    (Stroke::dashed(color_of(n), 1.4, "6 3"), label.as_str())
                }))
                .collect();
        legend(svg, legend_x, y + 8.0, &entries);
        svg.close_group();
    }

    /// The Nyquist panel of one loop: L = P C for 0 < w <= pi/h (solid;
    /// its mirror for negative frequencies faded), the critical point -1
    /// and the circle around it of radius 1/ms (the curve's closest
    /// approach, docs/conventions.md §9), in a square view of -1's
    /// neighbourhood (the curve is clipped to it).
    fn nyquist_panel(&self, svg: &mut Svg, m: &Magnitudes, rect: (f64, f64, f64, f64)) {
        let (x, y, w, h) = rect;
        let panel = Panel::new(x, y, w, h, (-2.5, 1.5), (-2.0, 2.0));
        svg.open_group("nyquist-panel", &[]);
        panel.draw_axes(
            svg,
            &AxisLabels {
                title: "Nyquist of L = P C",
                x_label: "Re L",
                y_label: "Im L",
                x_ticks: &[-2.0, -1.0, 0.0, 1.0],
                y_ticks: &[-2.0, -1.0, 0.0, 1.0, 2.0],
                x_log: false,
            },
            Stroke::solid("#444", 1.0),
        );
        svg.raw(&format!(
            "<clipPath id=\"clipnyq\"><rect x=\"{x}\" y=\"{y}\" width=\"{w}\" height=\"{h}\"/></clipPath>\n"
        ));
        svg.open_group("plot-area", &[("clip-path", "url(#clipnyq)".to_string())]);
        let ms = m
            .curves
            .iter()
            .find(|(n, _)| n == "S")
            .map(|(_, v)| v.iter().copied().fold(0.0, f64::max))
            .unwrap_or(0.0);
        if ms > 0.0 {
            let circle: Vec<(f64, f64)> = (0..=96)
                .map(|k| {
                    let t = k as f64 / 96.0 * std::f64::consts::TAU;
                    panel.at(-1.0 + t.cos() / ms, t.sin() / ms)
                })
                .collect();
            svg.polyline(
                &circle,
                Stroke::dashed(DESIRED, 1.0, "3 3"),
                "ms-circle",
                "",
            );
        }
        let finite = |(a, b): &(f64, f64)| a.is_finite() && b.is_finite();
        let curve: Vec<(f64, f64)> = m
            .loop_gain
            .iter()
            .filter(|p| finite(p))
            .map(|&(re, im)| panel.at(re, im))
            .collect();
        let mirror: Vec<(f64, f64)> = m
            .loop_gain
            .iter()
            .filter(|p| finite(p))
            .map(|&(re, im)| panel.at(re, -im))
            .collect();
        svg.polyline(
            &mirror,
            Stroke::solid(RESPONSE, 1.4).faded(0.35),
            "nyquist-mirror",
            "",
        );
        svg.polyline(&curve, Stroke::solid(RESPONSE, 1.6), "nyquist", "");
        svg.close_group();
        let (cx, cy) = panel.at(-1.0, 0.0);
        svg.cross(cx, cy, 4.0, BOUND, "critical-point", "");
        svg.close_group();
    }

    /// Draws the responses of another responses.csv (`bytes`, read as
    /// [`Self::from_csv`]) over this figure's, pair by pair by label.
    pub fn with_overlay(
        mut self,
        bytes: &[u8],
        source: &str,
        label: &str,
    ) -> Result<Self, PlotError> {
        let other = Self::from_csv(bytes, source, String::new(), self.horizon, &[], "")?;
        let responses = self
            .pairs
            .iter()
            .map(|p| {
                let found = other.pairs.iter().find(|o| o.label == p.label);
                (0..self.time.len())
                    .map(|k| {
                        found
                            .and_then(|o| o.response.get(k).copied())
                            .unwrap_or(f64::NAN)
                    })
                    .collect()
            })
            .collect();
        self.overlay = Some(Overlay {
            label: label.to_string(),
            responses,
        });
        Ok(self)
    }

    /// Inputs (columns) and outputs (rows) in order of first appearance.
    pub fn layout(&self) -> (Vec<String>, Vec<String>) {
        let mut inputs: Vec<String> = Vec::new();
        let mut outputs: Vec<String> = Vec::new();
        for p in &self.pairs {
            if !inputs.iter().any(|i| i == p.input()) {
                inputs.push(p.input().to_string());
            }
            if !outputs.iter().any(|o| o == p.output()) {
                outputs.push(p.output().to_string());
            }
        }
        (inputs, outputs)
    }

    /// The SVG document.
    pub fn render(&self) -> String {
        let (inputs, outputs) = self.layout();
        let (pw, ph) = (300.0, 165.0);
        let (left, gx, gy, right) = (70.0, 78.0, 72.0, 235.0);
        let width = left + inputs.len() as f64 * (pw + gx) - gx + right;
        let t_end = *self.time.last().expect("samples");
        let t_n = self
            .time
            .get(self.horizon)
            .copied()
            .unwrap_or(f64::INFINITY);
        let subtitle = format!(
            "samples 0..{} in the LP (N = {}, t = {}); lighter: the tail beyond N",
            self.horizon,
            self.horizon,
            super::svg::tick_label(super::svg::round_sig(t_n.min(t_end), 9))
        );
        // the title block first: its height sets the panels' top
        let top = title_block_end(width - left - 10.0, &self.title, &subtitle) + 26.0;
        let responses_height = top + outputs.len() as f64 * (ph + gy) - gy;
        let height = responses_height
            + 50.0
            + if self.magnitudes.is_some() {
                ph + gy
            } else {
                0.0
            };
        let mut svg = Svg::new(width, height);
        title_block(&mut svg, left, width - left - 10.0, &self.title, &subtitle);
        let (x0, x1, xt) = nice_range(0.0, t_end, 6);
        let x1 = if xt.len() > 1 && x1 > t_end {
            t_end
        } else {
            x1
        };
        let _ = x0;
        for (ci, input) in inputs.iter().enumerate() {
            for (ri, output) in outputs.iter().enumerate() {
                let Some((pi, p)) = self
                    .pairs
                    .iter()
                    .enumerate()
                    .find(|(_, p)| p.input() == input && p.output() == output)
                else {
                    continue;
                };
                let px0 = left + ci as f64 * (pw + gx);
                let py0 = top + ri as f64 * (ph + gy);
                self.panel(&mut svg, pi, p, (px0, py0, pw, ph), (x1, &xt), t_n);
            }
        }
        let lx = left + inputs.len() as f64 * (pw + gx) - gx + 24.0;
        let tight = format!("d + {} (b - d)", self.gamma_name);
        let mut entries = vec![(Stroke::solid(RESPONSE, 1.8), "step response")];
        if let Some(o) = &self.overlay {
            entries.push((Stroke::dashed(OVERLAY, 1.6, "5 2"), o.label.as_str()));
        }
        entries.extend([
            (Stroke::solid(BOUND, 1.4), "bounds"),
            (Stroke::dashed(TIGHT, 1.2, "6 3"), tight.as_str()),
            (Stroke::dashed(DESIRED, 1.0, "2 3"), "desired value"),
            (Stroke::dashed(HORIZON, 1.0, "4 4"), "horizon N"),
            (Stroke::solid(BINDING, 2.4), "binding pair (frame)"),
        ]);
        legend(&mut svg, lx, top + 8.0, &entries);
        if let Some(m) = &self.magnitudes {
            let w = inputs.len() as f64 * (pw + gx) - gx;
            let y = responses_height + gy;
            if m.loop_gain.is_empty() {
                self.magnitude_panel(&mut svg, m, (left, y, w, ph), lx);
            } else {
                // one loop: the Nyquist panel, square, at the right end
                self.magnitude_panel(&mut svg, m, (left, y, w - ph - gx, ph), lx);
                self.nyquist_panel(&mut svg, m, (left + w - ph, y, ph, ph));
            }
        }
        svg.finish(&self.title)
    }

    fn panel(
        &self,
        svg: &mut Svg,
        index: usize,
        p: &PairSeries,
        rect: (f64, f64, f64, f64),
        xs: (f64, &[f64]),
        t_n: f64,
    ) {
        let (x, y, w, h) = rect;
        let (x1, xt) = xs;
        // y range: the response, the user's bounds and the desired value;
        // the tightened bounds too unless they are far outside (gamma >> 1)
        let mut core = Vec::new();
        let mut tight = Vec::new();
        for k in 0..self.time.len() {
            core.push(p.response[k]);
            core.extend([p.lower[k], p.upper[k], p.desired[k]].into_iter().flatten());
            tight.extend([p.lower_tight[k], p.upper_tight[k]].into_iter().flatten());
        }
        let finite = |v: &&f64| v.is_finite();
        let core_lo = core
            .iter()
            .filter(finite)
            .copied()
            .fold(f64::INFINITY, f64::min);
        let core_hi = core
            .iter()
            .filter(finite)
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        let span = (core_hi - core_lo).max(1e-9);
        let near = tight
            .iter()
            .copied()
            .filter(|s| s.is_finite() && *s >= core_lo - span && *s <= core_hi + span);
        let (lo, hi) = near.fold((core_lo, core_hi), |(a, b), s| (a.min(s), b.max(s)));
        let (y0, y1, yt) = nice_range(lo, hi, 5);
        let panel = Panel::new(x, y, w, h, (0.0, x1), (y0, y1));
        svg.open_group(
            "panel",
            &[
                ("data-pair", p.label.clone()),
                ("data-binding", p.binding.to_string()),
            ],
        );
        let title = if p.binding {
            format!("{} (binding)", p.label)
        } else {
            p.label.clone()
        };
        panel.draw_axes(
            svg,
            &AxisLabels {
                title: &title,
                x_label: "time [s]",
                y_label: p.output(),
                x_ticks: xt,
                y_ticks: &yt,
                x_log: false,
            },
            if p.binding {
                Stroke::solid(BINDING, 2.4)
            } else {
                Stroke::solid("#444", 1.0)
            },
        );
        let clip = format!("clip{index}");
        svg.raw(&format!(
            "<clipPath id=\"{clip}\"><rect x=\"{x}\" y=\"{y}\" width=\"{w}\" height=\"{h}\"/></clipPath>\n"
        ));
        svg.open_group("plot-area", &[("clip-path", format!("url(#{clip})"))]);
        let n = self.horizon.min(self.time.len() - 1);
        for (vals, stroke, class) in [
            (&p.desired, Stroke::dashed(DESIRED, 1.0, "2 3"), "desired"),
            (
                &p.lower_tight,
                Stroke::dashed(TIGHT, 1.2, "6 3"),
                "lower-tight",
            ),
            (
                &p.upper_tight,
                Stroke::dashed(TIGHT, 1.2, "6 3"),
                "upper-tight",
            ),
            (&p.lower, Stroke::solid(BOUND, 1.4), "lower"),
            (&p.upper, Stroke::solid(BOUND, 1.4), "upper"),
        ] {
            for (run, faded) in staircases(&self.time, vals, n) {
                let pts: Vec<(f64, f64)> = run.iter().map(|(t, v)| panel.at(*t, *v)).collect();
                let s = if faded { stroke.faded(0.4) } else { stroke };
                svg.polyline(&pts, s, class, "");
            }
        }
        if t_n.is_finite() && t_n <= x1 {
            let (hx, _) = panel.at(t_n, 0.0);
            svg.line(
                hx,
                y,
                hx,
                y + h,
                Stroke::dashed(HORIZON, 1.0, "4 4"),
                "horizon",
            );
        }
        // a discrete signal: each sample held until the next ([`stairs`])
        let pts = |r: std::ops::Range<usize>| -> Vec<(f64, f64)> {
            let samples: Vec<(f64, f64)> = r
                .filter(|k| p.response[*k].is_finite())
                .map(|k| panel.at(self.time[k], p.response[k]))
                .collect();
            stairs(&samples)
        };
        svg.polyline(&pts(0..n + 1), Stroke::solid(RESPONSE, 1.8), "response", "");
        if n + 1 < self.time.len() {
            svg.polyline(
                &pts(n..self.time.len()),
                Stroke::solid(RESPONSE, 1.8).faded(0.4),
                "response-tail",
                "",
            );
        }
        if let Some(o) = &self.overlay {
            let r = &o.responses[index];
            let pts: Vec<(f64, f64)> = (0..self.time.len())
                .filter(|k| r[*k].is_finite())
                .map(|k| panel.at(self.time[k], r[k]))
                .collect();
            svg.polyline(
                &stairs(&pts),
                Stroke::dashed(OVERLAY, 1.6, "5 2"),
                "overlay-response",
                "",
            );
        }
        svg.close_group();
        if t_n.is_finite() && t_n <= x1 {
            let (hx, _) = panel.at(t_n, 0.0);
            svg.text(hx + 3.0, y + 11.0, "N", 10.0, "start", "horizon-label");
        }
        svg.close_group();
    }
}

const RESPONSE: &str = "#1f5fa8";
const BOUND: &str = "#c0392b";
const TIGHT: &str = "#e67e22";
const DESIRED: &str = "#7f8c8d";
const HORIZON: &str = "#555555";
const BINDING: &str = "#d35400";
const OVERLAY: &str = "#27ae60";
const MAGNITUDE: [&str; 4] = ["#1f5fa8", "#e67e22", "#8e44ad", "#16a085"];

/// Samples (t_k, v_k) drawn as a discrete signal: v_k held until t_{k+1},
/// a riser there: (t_0, v_0), (t_1, v_0), (t_1, v_1), ..., (t_n, v_n).
/// Sample k is the point 2k.
fn stairs(samples: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(2 * samples.len());
    for (i, &(t, v)) in samples.iter().enumerate() {
        if i > 0 {
            out.push((t, samples[i - 1].1));
        }
        out.push((t, v));
    }
    out
}

/// A bound sequence as staircases (the value at sample k holds on
/// [t_k, t_{k+1}), the last one on a half-sample), broken where the bound
/// is absent and at sample `n` (the horizon: later runs are drawn faded).
fn staircases(time: &[f64], vals: &[Option<f64>], n: usize) -> Vec<(Vec<(f64, f64)>, bool)> {
    let mut out: Vec<(Vec<(f64, f64)>, bool)> = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    let mut cur_faded = false;
    let dt = if time.len() > 1 {
        time[1] - time[0]
    } else {
        1.0
    };
    for k in 0..time.len() {
        let faded = k > n;
        if cur_faded != faded && !cur.is_empty() {
            // join the runs at the boundary
            let last = *cur.last().expect("nonempty");
            out.push((std::mem::take(&mut cur), cur_faded));
            cur.push(last);
        }
        cur_faded = faded;
        match vals[k] {
            Some(v) => {
                let t0 = time[k];
                let t1 = time.get(k + 1).copied().unwrap_or(t0 + 0.5 * dt);
                cur.push((t0, v));
                cur.push((t1, v));
            }
            None => {
                if cur.len() > 1 {
                    out.push((std::mem::take(&mut cur), cur_faded));
                }
                cur.clear();
            }
        }
    }
    if cur.len() > 1 {
        out.push((cur, cur_faded));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::{staircases, stairs};

    #[test]
    fn a_discrete_signal_holds_each_sample_until_the_next() {
        let s = stairs(&[(0.0, 1.0), (1.0, 3.0), (2.0, 2.0)]);
        assert_eq!(
            s,
            vec![(0.0, 1.0), (1.0, 1.0), (1.0, 3.0), (2.0, 3.0), (2.0, 2.0)]
        );
        assert!(stairs(&[]).is_empty());
    }

    #[test]
    fn staircases_break_at_gaps_and_at_the_horizon() {
        let t = [0.0, 1.0, 2.0, 3.0, 4.0];
        let v = [Some(1.0), Some(1.0), None, Some(2.0), Some(2.0)];
        let runs = staircases(&t, &v, 3);
        assert_eq!(runs.len(), 3);
        assert_eq!(
            runs[0].0,
            vec![(0.0, 1.0), (1.0, 1.0), (1.0, 1.0), (2.0, 1.0)]
        );
        assert!(!runs[0].1 && !runs[1].1 && runs[2].1);
        assert_eq!(runs[1].0, vec![(3.0, 2.0), (4.0, 2.0)]);
        assert_eq!(runs[2].0, vec![(4.0, 2.0), (4.0, 2.0), (4.5, 2.0)]);
    }
}
