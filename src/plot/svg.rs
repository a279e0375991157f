//! A small SVG writer for line charts and heat maps: linear scales, "nice"
//! ticks, panels with labelled axes. Plain SVG 1.1 with generic font
//! families, so the files render anywhere and need no fonts at build time.
//!
//! Every drawn element carries a `class` (and data values where a test or a
//! script may want them back), and tick labels sit at the pixel position of
//! their value, so a reader can recover the data-to-pixel map from the file.

use std::fmt::Write;

/// A linear map from data `[d0, d1]` to pixels `[p0, p1]`.
#[derive(Debug, Clone, Copy)]
pub struct Scale {
    pub d0: f64,
    pub d1: f64,
    pub p0: f64,
    pub p1: f64,
}

impl Scale {
    /// The pixel of data value `x`.
    pub fn map(&self, x: f64) -> f64 {
        if self.d1 == self.d0 {
            return 0.5 * (self.p0 + self.p1);
        }
        self.p0 + (x - self.d0) / (self.d1 - self.d0) * (self.p1 - self.p0)
    }
}

/// A data range padded to "nice" tick values: (lo, hi, ticks).
///
/// The step is 1, 2 or 5 times a power of ten giving about `target` ticks
/// (Heckbert's labelling); an empty or degenerate range is widened by one
/// unit (or 10 % of its magnitude) around its value.
pub fn nice_range(lo: f64, hi: f64, target: usize) -> (f64, f64, Vec<f64>) {
    let (mut lo, mut hi) = if lo.is_finite() && hi.is_finite() {
        (lo.min(hi), lo.max(hi))
    } else {
        (0.0, 1.0)
    };
    if hi - lo <= 1e-12 * lo.abs().max(hi.abs()).max(1e-300) {
        let w = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        lo -= w;
        hi += w;
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|f| f * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step - 1e-9).floor();
    let last = (hi / step + 1e-9).ceil();
    let ticks: Vec<f64> = (first as i64..=last as i64)
        .map(|i| clean(i as f64 * step, step))
        .collect();
    (first * step, last * step, ticks)
}

/// `x` rounded to the decimals that `step` needs (so 0.30000000000000004
/// prints as 0.3).
fn clean(x: f64, step: f64) -> f64 {
    let decimals = (-step.log10().floor()).clamp(0.0, 15.0) as i32;
    let f = 10f64.powi(decimals);
    (x * f).round() / f
}

/// A tick label: the shortest decimal that round-trips, scientific
/// notation for very large or small magnitudes.
pub fn tick_label(x: f64) -> String {
    crate::records::format::shortest(x, 1e-4..1e6)
}

pub use crate::records::format::round_sig;

/// XML text escaping.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A number for an SVG attribute: two decimals are sub-pixel.
fn px(x: f64) -> String {
    let r = (x * 100.0).round() / 100.0;
    if r == 0.0 { "0".into() } else { format!("{r}") }
}

/// An SVG document being written.
pub struct Svg {
    body: String,
    pub width: f64,
    pub height: f64,
}

/// Stroke styles used by the charts.
#[derive(Debug, Clone, Copy)]
pub struct Stroke<'a> {
    pub color: &'a str,
    pub width: f64,
    /// SVG dash array, e.g. "6 3"; None for solid.
    pub dash: Option<&'a str>,
    pub opacity: f64,
}

impl<'a> Stroke<'a> {
    pub fn solid(color: &'a str, width: f64) -> Self {
        Self {
            color,
            width,
            dash: None,
            opacity: 1.0,
        }
    }
    pub fn dashed(color: &'a str, width: f64, dash: &'a str) -> Self {
        Self {
            color,
            width,
            dash: Some(dash),
            opacity: 1.0,
        }
    }
    pub fn faded(self, opacity: f64) -> Self {
        Self { opacity, ..self }
    }
    fn attrs(&self) -> String {
        let mut s = format!(
            "fill=\"none\" stroke=\"{}\" stroke-width=\"{}\"",
            self.color,
            px(self.width)
        );
        if let Some(d) = self.dash {
            let _ = write!(s, " stroke-dasharray=\"{d}\"");
        }
        if self.opacity < 1.0 {
            let _ = write!(s, " stroke-opacity=\"{}\"", px(self.opacity));
        }
        s
    }
}

impl Svg {
    pub fn new(width: f64, height: f64) -> Self {
        Self {
            body: String::new(),
            width,
            height,
        }
    }

    /// Opens a group `<g class=...>` with extra raw attributes.
    pub fn open_group(&mut self, class: &str, attrs: &[(&str, String)]) {
        let _ = write!(self.body, "<g class=\"{}\"", escape(class));
        for (k, v) in attrs {
            let _ = write!(self.body, " {k}=\"{}\"", escape(v));
        }
        self.body.push_str(">\n");
    }

    /// Raw markup (for elements this writer has no method for).
    pub fn raw(&mut self, markup: &str) {
        self.body.push_str(markup);
    }

    pub fn close_group(&mut self) {
        self.body.push_str("</g>\n");
    }

    pub fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, fill: &str, extra: &str) {
        let _ = writeln!(
            self.body,
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"{fill}\" {extra}/>",
            px(x),
            px(y),
            px(w.max(0.0)),
            px(h.max(0.0))
        );
    }

    pub fn line(&mut self, x1: f64, y1: f64, x2: f64, y2: f64, stroke: Stroke, class: &str) {
        let _ = writeln!(
            self.body,
            "<line class=\"{class}\" x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" {}/>",
            px(x1),
            px(y1),
            px(x2),
            px(y2),
            stroke.attrs()
        );
    }

    /// A polyline through pixel points; nothing for fewer than one point.
    pub fn polyline(&mut self, points: &[(f64, f64)], stroke: Stroke, class: &str, extra: &str) {
        if points.is_empty() {
            return;
        }
        let pts: Vec<String> = points
            .iter()
            .map(|(x, y)| format!("{},{}", px(*x), px(*y)))
            .collect();
        let _ = writeln!(
            self.body,
            "<polyline class=\"{class}\" points=\"{}\" {} {extra}/>",
            pts.join(" "),
            stroke.attrs()
        );
    }

    pub fn circle(&mut self, x: f64, y: f64, r: f64, fill: &str, class: &str, extra: &str) {
        let _ = writeln!(
            self.body,
            "<circle class=\"{class}\" cx=\"{}\" cy=\"{}\" r=\"{}\" fill=\"{fill}\" {extra}/>",
            px(x),
            px(y),
            px(r)
        );
    }

    /// A hollow circle: a white disc ringed in `color`.
    pub fn ring(&mut self, x: f64, y: f64, r: f64, color: &str, class: &str, extra: &str) {
        let _ = writeln!(
            self.body,
            "<circle class=\"{class}\" cx=\"{}\" cy=\"{}\" r=\"{}\" fill=\"#fff\" stroke=\"{color}\" stroke-width=\"1.5\" {extra}/>",
            px(x),
            px(y),
            px(r)
        );
    }

    /// A cross marker (for infeasible points).
    pub fn cross(&mut self, x: f64, y: f64, r: f64, color: &str, class: &str, extra: &str) {
        let _ = writeln!(
            self.body,
            "<path class=\"{class}\" d=\"M{} {}L{} {}M{} {}L{} {}\" stroke=\"{color}\" stroke-width=\"1.5\" fill=\"none\" {extra}/>",
            px(x - r),
            px(y - r),
            px(x + r),
            px(y + r),
            px(x - r),
            px(y + r),
            px(x + r),
            px(y - r)
        );
    }

    /// Text; `anchor` is start, middle or end.
    pub fn text(&mut self, x: f64, y: f64, content: &str, size: f64, anchor: &str, class: &str) {
        self.text_element((x, y, None), content, size, anchor, class);
    }

    /// Text turned by -90 degrees about its anchor point (read bottom to
    /// top: a y axis' label).
    pub fn text_vertical(
        &mut self,
        x: f64,
        y: f64,
        content: &str,
        size: f64,
        anchor: &str,
        class: &str,
    ) {
        self.text_element((x, y, Some(-90.0)), content, size, anchor, class);
    }

    /// A `<text>` at (x, y), turned by `rotate` degrees about that point.
    fn text_element(
        &mut self,
        (x, y, rotate): (f64, f64, Option<f64>),
        content: &str,
        size: f64,
        anchor: &str,
        class: &str,
    ) {
        let rot = rotate
            .map(|r| format!(" transform=\"rotate({} {} {})\"", px(r), px(x), px(y)))
            .unwrap_or_default();
        let _ = writeln!(
            self.body,
            "<text class=\"{class}\" x=\"{}\" y=\"{}\" font-size=\"{}\" text-anchor=\"{anchor}\"{rot}>{}</text>",
            px(x),
            px(y),
            px(size),
            escape(content)
        );
    }

    /// A y-axis tick label, right-aligned at x and vertically centred on
    /// y (the pixel of its value).
    pub fn ytick_label(&mut self, x: f64, y: f64, content: &str, size: f64) {
        let _ = writeln!(
            self.body,
            "<text class=\"ytick\" x=\"{}\" y=\"{}\" font-size=\"{}\" text-anchor=\"end\" dominant-baseline=\"central\">{}</text>",
            px(x),
            px(y),
            px(size),
            escape(content)
        );
    }

    /// Centered text in a given colour.
    pub fn text_fill(&mut self, at: (f64, f64), content: &str, size: f64, class: &str, fill: &str) {
        let _ = writeln!(
            self.body,
            "<text class=\"{class}\" x=\"{}\" y=\"{}\" font-size=\"{}\" text-anchor=\"middle\" fill=\"{fill}\">{}</text>",
            px(at.0),
            px(at.1),
            px(size),
            escape(content)
        );
    }

    /// The finished document.
    pub fn finish(self, title: &str) -> String {
        format!(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"DejaVu Sans, Helvetica, Arial, sans-serif\">\n<title>{}</title>\n<rect x=\"0\" y=\"0\" width=\"{w}\" height=\"{h}\" fill=\"white\"/>\n{}</svg>\n",
            escape(title),
            self.body,
            w = px(self.width),
            h = px(self.height),
        )
    }
}

/// A rectangular plotting area with its scales.
#[derive(Debug, Clone, Copy)]
pub struct Panel {
    pub x: f64,
    pub y: f64,
    pub w: f64,
    pub h: f64,
    pub sx: Scale,
    pub sy: Scale,
}

/// Axis annotations of a panel.
pub struct AxisLabels<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub x_ticks: &'a [f64],
    pub y_ticks: &'a [f64],
    /// The x data are log10 of the values shown: tick t is labelled 10^t.
    pub x_log: bool,
}

impl Panel {
    /// A panel at pixel rectangle (x, y, w, h) showing data
    /// [x0, x1] x [y0, y1] (y upwards).
    pub fn new(x: f64, y: f64, w: f64, h: f64, xr: (f64, f64), yr: (f64, f64)) -> Self {
        Self {
            x,
            y,
            w,
            h,
            sx: Scale {
                d0: xr.0,
                d1: xr.1,
                p0: x,
                p1: x + w,
            },
            sy: Scale {
                d0: yr.0,
                d1: yr.1,
                p0: y + h,
                p1: y,
            },
        }
    }

    /// Data point to pixel.
    pub fn at(&self, x: f64, y: f64) -> (f64, f64) {
        (self.sx.map(x), self.sy.map(y))
    }

    /// Frame, grid, ticks with labels, axis labels and title. `frame` is
    /// the frame's stroke (a binding panel is drawn with a heavier one).
    pub fn draw_axes(&self, svg: &mut Svg, labels: &AxisLabels, frame: Stroke) {
        let grid = Stroke::solid("#e4e4e4", 0.7);
        for &t in labels.x_ticks {
            let px_ = self.sx.map(t);
            if px_ < self.x - 0.01 || px_ > self.x + self.w + 0.01 {
                continue;
            }
            svg.line(px_, self.y, px_, self.y + self.h, grid, "grid");
            svg.line(
                px_,
                self.y + self.h,
                px_,
                self.y + self.h + 4.0,
                Stroke::solid("#444", 1.0),
                "tick",
            );
            let label = if labels.x_log {
                tick_label(round_sig(10f64.powf(t), 6))
            } else {
                tick_label(t)
            };
            svg.text(px_, self.y + self.h + 15.0, &label, 10.0, "middle", "xtick");
        }
        for &t in labels.y_ticks {
            let py = self.sy.map(t);
            if py < self.y - 0.01 || py > self.y + self.h + 0.01 {
                continue;
            }
            svg.line(self.x, py, self.x + self.w, py, grid, "grid");
            svg.line(
                self.x - 4.0,
                py,
                self.x,
                py,
                Stroke::solid("#444", 1.0),
                "tick",
            );
            svg.ytick_label(self.x - 6.0, py, &tick_label(t), 10.0);
        }
        svg.rect(
            self.x,
            self.y,
            self.w,
            self.h,
            "none",
            &format!(
                "class=\"frame\" stroke=\"{}\" stroke-width=\"{}\"",
                frame.color,
                px(frame.width)
            ),
        );
        if !labels.title.is_empty() {
            svg.text(
                self.x + self.w / 2.0,
                self.y - 7.0,
                labels.title,
                12.0,
                "middle",
                "panel-title",
            );
        }
        svg.text(
            self.x + self.w / 2.0,
            self.y + self.h + 30.0,
            labels.x_label,
            11.0,
            "middle",
            "xlabel",
        );
        let (lx, ly) = (self.x - 42.0, self.y + self.h / 2.0);
        svg.text_vertical(lx, ly, labels.y_label, 11.0, "middle", "ylabel");
    }
}

/// Average advance of a character of the generic sans-serif font, as a
/// fraction of the font size (an estimate on the wide side, so that text
/// laid out by it fits).
pub const CHAR_WIDTH: f64 = 0.6;

/// `text` broken at spaces into lines of at most `width` pixels at font
/// `size` ([`CHAR_WIDTH`]); a word longer than a line stays whole.
pub fn wrap(text: &str, width: f64, size: f64) -> Vec<String> {
    let max_chars = ((width / (CHAR_WIDTH * size)).floor() as usize).max(8);
    let mut lines: Vec<String> = Vec::new();
    let mut cur = String::new();
    for word in text.split(' ') {
        if !cur.is_empty() && cur.chars().count() + 1 + word.chars().count() > max_chars {
            lines.push(std::mem::take(&mut cur));
        }
        if !cur.is_empty() {
            cur.push(' ');
        }
        cur.push_str(word);
    }
    if !cur.is_empty() {
        lines.push(cur);
    }
    lines
}

/// The y below a [`title_block`] of `title` and `subtitle` wrapped to
/// `width` pixels (where a figure's content may start).
pub fn title_block_end(width: f64, title: &str, subtitle: &str) -> f64 {
    24.0 + 18.0 * wrap(title, width, 14.0).len() as f64
        + 14.0 * wrap(subtitle, width, 11.0).len() as f64
}

/// A figure's title (14 px) and subtitle (11 px) from (x, 24) down,
/// each wrapped to `width` pixels; returns the y below the last line.
pub fn title_block(svg: &mut Svg, x: f64, width: f64, title: &str, subtitle: &str) -> f64 {
    let mut y = 24.0;
    for line in wrap(title, width, 14.0) {
        svg.text(x, y, &line, 14.0, "start", "figure-title");
        y += 18.0;
    }
    for line in wrap(subtitle, width, 11.0) {
        svg.text(x, y, &line, 11.0, "start", "figure-subtitle");
        y += 14.0;
    }
    y
}

/// A legend: one row per (stroke or marker, text), at the top-left corner
/// (x, y) of its box.
pub fn legend(svg: &mut Svg, x: f64, y: f64, entries: &[(Stroke, &str)]) {
    svg.open_group("legend", &[]);
    for (i, (s, label)) in entries.iter().enumerate() {
        let yy = y + 14.0 * i as f64;
        svg.line(x, yy, x + 22.0, yy, *s, "legend-line");
        svg.text(x + 28.0, yy + 3.5, label, 10.0, "start", "legend-text");
    }
    svg.close_group();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_ranges_cover_the_data_with_round_steps() {
        let (lo, hi, t) = nice_range(0.03, 0.97, 5);
        assert!(lo <= 0.03 && hi >= 0.97);
        assert_eq!(t, vec![0.0, 0.2, 0.4, 0.6, 0.8, 1.0]);
        let (lo, hi, t) = nice_range(-14.25, 10.15, 6);
        assert_eq!((lo, hi), (-15.0, 15.0));
        assert_eq!(t.len(), 7);
        // a constant signal still gets a range
        let (lo, hi, _) = nice_range(1.0, 1.0, 5);
        assert!(lo < 1.0 && hi > 1.0);
        let (lo, hi, _) = nice_range(0.0, 0.0, 5);
        assert!(lo < 0.0 && hi > 0.0);
    }

    #[test]
    fn scales_map_ends_and_invert_y() {
        let p = Panel::new(10.0, 20.0, 100.0, 50.0, (0.0, 2.0), (-1.0, 1.0));
        assert_eq!(p.at(0.0, -1.0), (10.0, 70.0));
        assert_eq!(p.at(2.0, 1.0), (110.0, 20.0));
        assert_eq!(p.at(1.0, 0.0), (60.0, 45.0));
    }

    #[test]
    fn wrapped_lines_fit_their_width_and_keep_every_word() {
        let t = "Frontier: smallest feasible settle_time [s] against actuator_limit, one line per q_order";
        let lines = wrap(t, 550.0, 14.0);
        assert!(lines.len() > 1);
        for l in &lines {
            assert!(l.chars().count() as f64 * CHAR_WIDTH * 14.0 <= 550.0, "{l}");
        }
        assert_eq!(lines.join(" "), t);
        assert_eq!(wrap("short", 550.0, 14.0), vec!["short"]);
    }

    #[test]
    fn text_is_escaped() {
        let mut s = Svg::new(10.0, 10.0);
        s.text(0.0, 0.0, "d->u <&>", 10.0, "start", "t");
        let doc = s.finish("a & b");
        assert!(doc.contains("d-&gt;u &lt;&amp;&gt;"));
        assert!(doc.contains("<title>a &amp; b</title>"));
    }
}
