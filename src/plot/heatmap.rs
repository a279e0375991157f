//! gamma.svg: gamma of a full grid over two chosen axes, the other axes
//! held at one value each (default: their largest, the loosest for the
//! standard axes), from designs.csv streamed row by row.
//!
//! Colour: log10(gamma) clipped to [-1, 1] on a diverging scale, blue for
//! gamma < 1 (bounds met with room), white at 1, red above; each cell
//! prints its gamma and carries it as `data-gamma`.
//!
//! then_peak.svg (a sweep with a second stage, docs/conventions.md §13):
//! the same slice coloured by t* (`then_peak`, the smallest peak reached)
//! on log10(t*) over [0, 1] (1 to 10), white to dark, each cell carrying
//! it as `data-value`; the black line is gamma.svg's (bounds met inside).

use std::path::Path;

use super::PlotError;
use super::svg::{Svg, escape, tick_label, title_block, title_block_end};
use crate::records::format::axis_label;
use crate::records::table::{TableStream, designs_axes, distinct};

/// `--heat-x`, `--heat-y` and `--at AXIS=VALUE` of `qsweep plot`.
#[derive(Debug, Clone, Default)]
pub struct HeatOptions {
    pub x: Option<String>,
    pub y: Option<String>,
    pub at: Vec<(String, f64)>,
    /// Axis name -> unit (run.json's `units`), shown as `name [unit]`.
    pub units: std::collections::BTreeMap<String, String>,
}

/// A diverging colour for gamma: blue below 1, white at 1, red above, on
/// log10(gamma) clipped to [-1, 1].
pub fn gamma_color(gamma: f64) -> String {
    let t = gamma.log10().clamp(-1.0, 1.0);
    let (end, t) = if t < 0.0 {
        ((33.0, 102.0, 172.0), -t)
    } else {
        ((178.0, 24.0, 43.0), t)
    };
    let mix = |a: f64| (255.0 + (a - 255.0) * t).round() as u8;
    format!("#{:02x}{:02x}{:02x}", mix(end.0), mix(end.1), mix(end.2))
}

/// What a map colours its cells by.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeatValue {
    /// gamma (gamma.svg).
    Gamma,
    /// t* of the second stage (then_peak.svg).
    ThenPeak,
}

impl HeatValue {
    fn column(self) -> &'static str {
        match self {
            Self::Gamma => "gamma",
            Self::ThenPeak => "then_peak",
        }
    }

    fn color(self, v: f64) -> String {
        match self {
            Self::Gamma => gamma_color(v),
            Self::ThenPeak => peak_color(v),
        }
    }
}

/// A sequential colour for a peak t >= 1: white at 1 to dark green at 10
/// and above, on log10(t).
pub fn peak_color(t: f64) -> String {
    let s = t.log10().clamp(0.0, 1.0);
    let end = (0.0, 68.0, 27.0);
    let mix = |a: f64| (255.0 + (a - 255.0) * s).round() as u8;
    format!("#{:02x}{:02x}{:02x}", mix(end.0), mix(end.1), mix(end.2))
}

/// One cell of the map.
struct Cell {
    xi: usize,
    yi: usize,
    gamma: Option<f64>,
    /// The coloured value (gamma, or t*).
    value: Option<f64>,
    status: String,
    design_id: String,
}

/// Draws gamma.svg from designs.csv; `default_x` is the frontier's axis
/// when there is one.
pub fn gamma_svg(
    path: &Path,
    default_x: Option<&str>,
    opts: &HeatOptions,
) -> Result<String, PlotError> {
    heat_svg(path, default_x, opts, HeatValue::Gamma)
}

/// Whether designs.csv has a second stage's t* column.
pub fn has_then_peak(path: &Path) -> bool {
    TableStream::open(path).is_ok_and(|t| t.col("then_peak").is_some())
}

/// gamma.svg, or then_peak.svg, from designs.csv: the slice of the grid
/// ([`read_slice`]) drawn as cells, the feasibility boundary, the axes and
/// the colour bar.
pub fn heat_svg(
    path: &Path,
    default_x: Option<&str>,
    opts: &HeatOptions,
    value: HeatValue,
) -> Result<String, PlotError> {
    let slice = read_slice(path, default_x, opts, value)?;
    let HeatSlice {
        axes,
        x,
        y,
        values,
        fixed,
        cells,
    } = &slice;
    let (x, y) = (*x, *y);
    let (nx, ny) = (values[x].len(), values[y].len());
    let cw = (640.0 / nx as f64).clamp(14.0, 60.0);
    let ch = (420.0 / ny as f64).clamp(14.0, 40.0);
    let left = 90.0;
    let w = cw * nx as f64;
    let h = ch * ny as f64;
    let width = left + w + 150.0;
    let fixed_text: Vec<String> = fixed
        .iter()
        .map(|(k, v)| format!("{} = {}", axes[*k], tick_label(*v)))
        .collect();
    let title = match value {
        HeatValue::Gamma => format!("gamma over {} and {}", axes[x], axes[y]),
        HeatValue::ThenPeak => format!(
            "the smallest peak t* of the second stage over {} and {}",
            axes[x], axes[y]
        ),
    };
    let legend = match value {
        HeatValue::Gamma => "blue: bounds met (gamma <= 1, inside the black line), red: not met",
        HeatValue::ThenPeak => {
            "darker: a larger peak; bounds met inside the black line (gamma <= 1)"
        }
    };
    let subtitle = if fixed_text.is_empty() {
        legend.to_string()
    } else {
        format!("at {}; {legend}", fixed_text.join(", "))
    };
    // the title block first: its height sets the map's top
    let top = (title_block_end(width - left - 10.0, &title, &subtitle) + 14.0).max(70.0);
    let mut svg = Svg::new(width, top + h + 70.0);
    title_block(&mut svg, left, width - left - 10.0, &title, &subtitle);
    let at = Layout {
        left,
        top,
        cw,
        ch,
        w,
        h,
        ny,
    };
    svg.open_group(
        "heatmap",
        &[
            ("data-x-axis", axes[x].clone()),
            ("data-y-axis", axes[y].clone()),
            ("data-fixed", fixed_text.join(", ")),
        ],
    );
    draw_cells(&mut svg, &slice, &at, value);
    svg.close_group();
    draw_boundary(&mut svg, cells, &at);
    let labels = (
        axis_label(&axes[x], &opts.units),
        axis_label(&axes[y], &opts.units),
    );
    draw_axes(&mut svg, &slice, &at, &labels);
    draw_colorbar(&mut svg, &at, value);
    Ok(svg.finish(&title))
}

/// The map's slice of designs.csv: the axes, the two plotted (x, y), every
/// axis' sorted values, the other axes' fixed values, and the cells.
struct HeatSlice {
    axes: Vec<String>,
    x: usize,
    y: usize,
    values: Vec<Vec<f64>>,
    fixed: Vec<(usize, f64)>,
    cells: Vec<Cell>,
}

/// The cells' geometry: the plot area's corner, a cell's width and height,
/// the area's width and height, and the number of rows.
struct Layout {
    left: f64,
    top: f64,
    cw: f64,
    ch: f64,
    w: f64,
    h: f64,
    ny: usize,
}

impl Layout {
    /// The top-left corner of cell (xi, yi); y upwards: the largest value on
    /// top.
    fn corner(&self, xi: usize, yi: usize) -> (f64, f64) {
        (
            self.left + xi as f64 * self.cw,
            self.top + (self.ny - 1 - yi) as f64 * self.ch,
        )
    }
}

/// Reads the slice of designs.csv that the map draws (two passes: the
/// axes' values, then the cells at the fixed values of the other axes).
fn read_slice(
    path: &Path,
    default_x: Option<&str>,
    opts: &HeatOptions,
    value: HeatValue,
) -> Result<HeatSlice, PlotError> {
    let file = path.display().to_string();
    let err = |m: String| PlotError::Input {
        file: file.clone(),
        message: m,
    };
    let open = || TableStream::open(path);
    let mut rd = open()?;
    let header = rd.header.clone();
    let axes = designs_axes(&header, &file)?;
    let (status, gamma) = (
        header.iter().position(|h| h == "status").expect("checked"),
        header
            .iter()
            .position(|h| h == "gamma")
            .ok_or_else(|| err("expected a column `gamma`".into()))?,
    );
    let value_col = header
        .iter()
        .position(|h| h == value.column())
        .ok_or_else(|| err(format!("expected a column `{}`", value.column())))?;
    let pick = |opt: &str, name: &str| -> Result<usize, PlotError> {
        axes.iter()
            .position(|a| a == name)
            .ok_or_else(|| PlotError::Option {
                option: opt.into(),
                message: format!(
                    "expected one of {} (the grid's axes), got \"{name}\"",
                    axes.join(", ")
                ),
            })
    };
    if axes.len() < 2 {
        return Err(err("a heat map needs a grid of at least two axes".into()));
    }
    let x = match &opts.x {
        Some(n) => pick("--heat-x", n)?,
        None => default_x
            .and_then(|d| axes.iter().position(|a| a == d))
            .unwrap_or(0),
    };
    let y = match &opts.y {
        Some(n) => pick("--heat-y", n)?,
        None => axes
            .iter()
            .position(|a| a == "actuator_limit")
            .filter(|k| *k != x)
            .unwrap_or(if x == 0 { 1 } else { 0 }),
    };
    if x == y {
        return Err(PlotError::Option {
            option: "--heat-y".into(),
            message: format!("\"{}\" is already the x axis", axes[x]),
        });
    }
    for (name, _) in &opts.at {
        let k = pick("--at", name)?;
        if k == x || k == y {
            return Err(PlotError::Option {
                option: "--at".into(),
                message: format!("\"{name}\" is a plotted axis"),
            });
        }
    }
    // first pass: the axes' values
    let mut values: Vec<Vec<f64>> = vec![Vec::new(); axes.len()];
    let mut rows = 0usize;
    for rec in rd.records() {
        let rec = rec?;
        rows += 1;
        for (k, vals) in values.iter_mut().enumerate() {
            if let Some(v) = rec.get(k + 1).and_then(|s| s.parse::<f64>().ok())
                && !vals.contains(&v)
            {
                vals.push(v);
            }
        }
    }
    if rows == 0 {
        return Err(err(
            "the run has no rows yet (a run stopped before its first design finished): \
             `qsweep run --resume` continues it"
                .into(),
        ));
    }
    for v in values.iter_mut() {
        *v = distinct(v.iter().copied());
        v.sort_by(f64::total_cmp);
    }
    let mut fixed: Vec<(usize, f64)> = Vec::new();
    for k in (0..axes.len()).filter(|k| *k != x && *k != y) {
        let v = match opts.at.iter().find(|(n, _)| *n == axes[k]) {
            Some((_, want)) => *values[k]
                .iter()
                .find(|v| (**v - want).abs() <= 1e-9 * want.abs().max(1.0))
                .ok_or_else(|| PlotError::Option {
                    option: "--at".into(),
                    message: format!(
                        "{} = {want} is not on the grid (values: {})",
                        axes[k],
                        values[k]
                            .iter()
                            .map(|v| tick_label(*v))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                })?,
            None => *values[k]
                .last()
                .ok_or_else(|| err(format!("no values of {}", axes[k])))?,
        };
        fixed.push((k, v));
    }
    // second pass: the slice
    let mut cells = Vec::new();
    let mut second = open()?;
    for rec in second.records() {
        let rec = rec?;
        let num = |k: usize| rec.get(k + 1).and_then(|s| s.parse::<f64>().ok());
        if !fixed.iter().all(|(k, v)| num(*k) == Some(*v)) {
            continue;
        }
        let (Some(xv), Some(yv)) = (num(x), num(y)) else {
            continue;
        };
        cells.push(Cell {
            xi: values[x].iter().position(|v| *v == xv).expect("seen"),
            yi: values[y].iter().position(|v| *v == yv).expect("seen"),
            gamma: rec.get(gamma).and_then(|s| s.parse().ok()),
            value: rec.get(value_col).and_then(|s| s.parse().ok()),
            status: rec.get(status).unwrap_or("").to_string(),
            design_id: rec.get(0).unwrap_or("").to_string(),
        });
    }
    Ok(HeatSlice {
        axes,
        x,
        y,
        values,
        fixed,
        cells,
    })
}

/// The cells, coloured by `value`, with their data attributes and (where
/// they fit) their labels.
fn draw_cells(svg: &mut Svg, slice: &HeatSlice, at: &Layout, value: HeatValue) {
    let (values, x, y) = (&slice.values, slice.x, slice.y);
    let (cw, ch) = (at.cw, at.ch);
    for c in &slice.cells {
        // y upwards: the largest value on top
        let (cx, cy) = at.corner(c.xi, c.yi);
        let (fill, class) = match (c.status.as_str(), c.value) {
            ("solved", Some(g)) if g.is_finite() && g > 0.0 => (value.color(g), "cell"),
            _ => ("#bdbdbd".to_string(), "cell-unsolved"),
        };
        svg.rect(
            cx,
            cy,
            cw,
            ch,
            &fill,
            &format!(
                "class=\"{class}\" data-design=\"{}\" data-x=\"{}\" data-y=\"{}\" data-gamma=\"{}\"{} data-status=\"{}\" stroke=\"white\" stroke-width=\"0.5\"",
                escape(&c.design_id),
                values[x][c.xi],
                values[y][c.yi],
                c.gamma.map(|g| g.to_string()).unwrap_or_default(),
                match value {
                    HeatValue::Gamma => String::new(),
                    HeatValue::ThenPeak => format!(
                        " data-value=\"{}\"",
                        c.value.map(|v| v.to_string()).unwrap_or_default()
                    ),
                },
                escape(&c.status)
            ),
        );
        if cw >= 30.0 && ch >= 14.0 {
            let label = match c.value {
                Some(g) if c.status == "solved" => format!("{}", super::svg::round_sig(g, 3)),
                _ => c.status.chars().take(6).collect(),
            };
            let dark = c.value.is_some_and(|g| match value {
                HeatValue::Gamma => g.log10().abs() > 0.6,
                HeatValue::ThenPeak => g.log10() > 0.6,
            });
            svg.text_fill(
                (cx + cw / 2.0, cy + ch / 2.0 + 3.5),
                &label,
                9.0,
                "cell-label",
                if dark { "white" } else { "black" },
            );
        }
    }
}

/// The feasibility boundary: edges between a cell with gamma <= 1 and a
/// neighbour with gamma > 1 (or unsolved).
fn draw_boundary(svg: &mut Svg, cells: &[Cell], at: &Layout) {
    let (cw, ch) = (at.cw, at.ch);
    let feasible = |xi: usize, yi: usize| -> Option<bool> {
        cells
            .iter()
            .find(|c| c.xi == xi && c.yi == yi)
            .map(|c| c.status == "solved" && c.gamma.is_some_and(|g| g <= 1.0))
    };
    svg.open_group("boundary", &[]);
    let edge = super::svg::Stroke::solid("#111", 2.0);
    for c in cells {
        if feasible(c.xi, c.yi) != Some(true) {
            continue;
        }
        let (cx, cy) = at.corner(c.xi, c.yi);
        if c.xi > 0 && feasible(c.xi - 1, c.yi) == Some(false) {
            svg.line(cx, cy, cx, cy + ch, edge, "boundary-edge");
        }
        if feasible(c.xi + 1, c.yi) == Some(false) {
            svg.line(cx + cw, cy, cx + cw, cy + ch, edge, "boundary-edge");
        }
        if c.yi > 0 && feasible(c.xi, c.yi - 1) == Some(false) {
            svg.line(cx, cy + ch, cx + cw, cy + ch, edge, "boundary-edge");
        }
        if feasible(c.xi, c.yi + 1) == Some(false) {
            svg.line(cx, cy, cx + cw, cy, edge, "boundary-edge");
        }
    }
    svg.close_group();
}

/// The tick labels and the axis names.
fn draw_axes(svg: &mut Svg, slice: &HeatSlice, at: &Layout, (x_label, y_label): &(String, String)) {
    let (values, x, y) = (&slice.values, slice.x, slice.y);
    let Layout {
        left,
        top,
        cw,
        ch,
        w,
        h,
        ny,
    } = *at;
    for (i, v) in values[x].iter().enumerate() {
        svg.text(
            left + (i as f64 + 0.5) * cw,
            top + h + 14.0,
            &tick_label(*v),
            9.0,
            "middle",
            "xtick",
        );
    }
    for (i, v) in values[y].iter().enumerate() {
        svg.ytick_label(
            left - 6.0,
            top + (ny - 1 - i) as f64 * ch + ch / 2.0,
            &tick_label(*v),
            9.0,
        );
    }
    svg.text(
        left + w / 2.0,
        top + h + 34.0,
        x_label,
        11.0,
        "middle",
        "xlabel",
    );
    svg.text_vertical(
        left - 55.0,
        top + h / 2.0,
        y_label,
        11.0,
        "middle",
        "ylabel",
    );
}

/// The colour bar right of the map, with its ticks and name.
fn draw_colorbar(svg: &mut Svg, at: &Layout, value: HeatValue) {
    let Layout {
        left, top, w, h, ..
    } = *at;
    // colour bar
    let (bx, by, bh) = (left + w + 30.0, top, h.max(120.0));
    svg.open_group("colorbar", &[]);
    let steps = 40;
    // t in [0, 1] from the top: gamma 10^(1 - 2t), t* 10^(1 - t)
    let at = |t: f64| match value {
        HeatValue::Gamma => 10f64.powf(1.0 - 2.0 * t),
        HeatValue::ThenPeak => 10f64.powf(1.0 - t),
    };
    for i in 0..steps {
        let t = (i as f64 + 0.5) / steps as f64;
        svg.rect(
            bx,
            by + i as f64 * bh / steps as f64,
            16.0,
            bh / steps as f64 + 0.3,
            &value.color(at(t)),
            "",
        );
    }
    let ticks: &[(f64, &str)] = match value {
        HeatValue::Gamma => &[
            (10.0, ">= 10"),
            (3.0, "3"),
            (1.0, "1"),
            (0.3, "0.3"),
            (0.1, "<= 0.1"),
        ],
        HeatValue::ThenPeak => &[(10.0, ">= 10"), (5.0, "5"), (2.0, "2"), (1.0, "1")],
    };
    for &(g, label) in ticks {
        let t = match value {
            HeatValue::Gamma => (1.0 - g.log10()) / 2.0,
            HeatValue::ThenPeak => 1.0 - g.log10(),
        };
        let yy = by + t * bh;
        svg.text(bx + 22.0, yy + 3.5, label, 9.0, "start", "colorbar-tick");
    }
    let name = match value {
        HeatValue::Gamma => "gamma",
        HeatValue::ThenPeak => "t*",
    };
    svg.text(bx, by - 8.0, name, 10.0, "start", "colorbar-title");
    svg.close_group();
}

#[cfg(test)]
mod tests {
    use super::{gamma_color, peak_color};

    #[test]
    fn peak_colours_darken_from_one_to_ten() {
        assert_eq!(peak_color(1.0), "#ffffff");
        assert_eq!(peak_color(10.0), "#00441b");
        assert_eq!(peak_color(50.0), "#00441b");
        assert_ne!(peak_color(2.0), peak_color(5.0));
    }

    #[test]
    fn colours_diverge_at_one() {
        assert_eq!(gamma_color(1.0), "#ffffff");
        assert_eq!(gamma_color(0.1), "#2166ac");
        assert_eq!(gamma_color(0.01), "#2166ac");
        assert_eq!(gamma_color(10.0), "#b2182b");
        assert_ne!(gamma_color(0.5), gamma_color(2.0));
    }
}
