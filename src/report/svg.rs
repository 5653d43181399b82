//! A small SVG plotting module for the report: linear and logarithmic axes with ticks
//! and labels, lines (simplified to the pixel), markers, error bars, contour segments,
//! reference lines, text and a legend. Output is plain SVG markup (no scripts, no
//! external resources), so a page embeds it inline and any browser renders it.

use std::fmt::Write;

/// How an axis maps data to pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Scale {
    Linear,
    Log,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    pub label: String,
    pub scale: Scale,
    pub min: f64,
    pub max: f64,
}

impl Axis {
    pub fn linear(label: &str, min: f64, max: f64) -> Self {
        Self::new(label, Scale::Linear, min, max)
    }

    pub fn log(label: &str, min: f64, max: f64) -> Self {
        Self::new(label, Scale::Log, min, max)
    }

    fn new(label: &str, scale: Scale, min: f64, max: f64) -> Self {
        let (mut min, mut max) = (min, max);
        if !(min.is_finite() && max.is_finite()) || (scale == Scale::Log && min <= 0.0) {
            (min, max) = if scale == Scale::Log {
                (0.1, 10.0)
            } else {
                (0.0, 1.0)
            };
        }
        if max <= min {
            let d = if scale == Scale::Log {
                min
            } else {
                min.abs().max(1e-12) * 0.1
            };
            (min, max) = if scale == Scale::Log {
                (min / 2.0, min * 2.0)
            } else {
                (min - d, max + d)
            };
        }
        Self {
            label: label.into(),
            scale,
            min,
            max,
        }
    }

    /// An axis spanning `values` with a margin of `pad` of the span (a factor for log).
    pub fn fit(label: &str, scale: Scale, values: impl IntoIterator<Item = f64>, pad: f64) -> Self {
        let v: Vec<f64> = values
            .into_iter()
            .filter(|x| x.is_finite() && (scale == Scale::Linear || *x > 0.0))
            .collect();
        let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        match scale {
            Scale::Linear => {
                let d = (hi - lo).max(hi.abs() * 1e-6).max(1e-300) * pad;
                Self::linear(label, lo - d, hi + d)
            }
            Scale::Log => {
                let f = (hi / lo).max(1.0001).powf(pad);
                Self::log(label, lo / f, hi * f)
            }
        }
    }

    /// Position of `v` as a fraction of the axis (0 at min, 1 at max).
    fn frac(&self, v: f64) -> f64 {
        match self.scale {
            Scale::Linear => (v - self.min) / (self.max - self.min),
            Scale::Log => (v.ln() - self.min.ln()) / (self.max.ln() - self.min.ln()),
        }
    }

    /// Major ticks (value, label) and unlabelled minor ticks.
    pub fn ticks(&self) -> (Vec<(f64, String)>, Vec<f64>) {
        match self.scale {
            Scale::Linear => {
                let step = nice_step((self.max - self.min) / 5.0);
                let dec = (-step.log10().floor()).max(0.0) as usize;
                let mut v = (self.min / step).ceil() * step;
                let mut major = Vec::new();
                while v <= self.max + step * 1e-9 {
                    let x = if v.abs() < step * 1e-9 { 0.0 } else { v };
                    major.push((x, format!("{x:.dec$}")));
                    v += step;
                }
                (major, Vec::new())
            }
            Scale::Log => {
                let (lo, hi) = (
                    self.min.log10().floor() as i32,
                    self.max.log10().ceil() as i32,
                );
                let decades = self.max.log10() - self.min.log10();
                let labelled: &[f64] = if decades < 1.2 {
                    &[1.0, 2.0, 3.0, 5.0]
                } else if decades < 2.5 {
                    &[1.0, 2.0, 5.0]
                } else {
                    &[1.0]
                };
                let (mut major, mut minor) = (Vec::new(), Vec::new());
                for e in lo..=hi {
                    for m in 1..10 {
                        let v = m as f64 * 10f64.powi(e);
                        if v < self.min * (1.0 - 1e-9) || v > self.max * (1.0 + 1e-9) {
                            continue;
                        }
                        if labelled.contains(&(m as f64)) {
                            major.push((v, fmt_num(v)));
                        } else {
                            minor.push(v);
                        }
                    }
                }
                (major, minor)
            }
        }
    }
}

/// 1, 2 or 5 times a power of ten, at least `raw`.
fn nice_step(raw: f64) -> f64 {
    let p = 10f64.powf(raw.abs().max(1e-300).log10().floor());
    let m = raw / p;
    p * if m <= 1.0 {
        1.0
    } else if m <= 2.0 {
        2.0
    } else if m <= 5.0 {
        5.0
    } else {
        10.0
    }
}

/// A number with as many digits as it needs (at most 4 significant).
pub fn fmt_num(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-4..1e6).contains(&a) {
        return format!("{v:.1e}");
    }
    let dec = (3 - a.log10().floor() as i32).max(0) as usize;
    let s = format!("{v:.dec$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Marker shapes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Marker {
    Circle,
    Square,
    Triangle,
    Diamond,
    Cross,
}

/// Stroke of a line or marker outline.
#[derive(Debug, Clone, PartialEq)]
pub struct Style {
    pub color: String,
    pub width: f64,
    /// SVG dash array, e.g. "6 3".
    pub dash: Option<String>,
}

impl Style {
    pub fn solid(color: &str, width: f64) -> Self {
        Self {
            color: color.into(),
            width,
            dash: None,
        }
    }
    pub fn dashed(color: &str, width: f64, dash: &str) -> Self {
        Self {
            color: color.into(),
            width,
            dash: Some(dash.into()),
        }
    }
    fn attrs(&self) -> String {
        let mut s = format!(
            r#"stroke="{}" stroke-width="{}" fill="none""#,
            self.color, self.width
        );
        if let Some(d) = &self.dash {
            let _ = write!(s, r#" stroke-dasharray="{d}""#);
        }
        s
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Item {
    Line(Vec<(f64, f64)>, Style),
    Points(Vec<(f64, f64)>, Marker, String, f64),
    /// (x, y, low, high) vertical bars.
    ErrorBars(Vec<(f64, f64, f64, f64)>, Style),
    Segments(Vec<[(f64, f64); 2]>, Style),
    Text(f64, f64, String, String),
    HLine(f64, Style),
    /// Axis-aligned rectangle outline (x0, y0, x1, y1).
    Rect([f64; 4], Style),
    /// A filled vertical band between two x values, under the data.
    Band(f64, f64, String),
}

/// Where the legend box sits inside the plot area.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LegendPos {
    TopRight,
    BottomRight,
    TopLeft,
}

/// A legend entry: how it is drawn and its text.
#[derive(Debug, Clone, PartialEq)]
pub struct LegendEntry {
    pub text: String,
    pub line: Option<Style>,
    pub marker: Option<(Marker, String)>,
}

/// One chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Plot {
    /// Unique within the page (clip-path id).
    pub id: String,
    pub title: String,
    pub width: f64,
    pub height: f64,
    pub x: Axis,
    pub y: Axis,
    items: Vec<Item>,
    pub legend: Vec<LegendEntry>,
    pub legend_pos: LegendPos,
}

const LEFT: f64 = 62.0;
const RIGHT: f64 = 14.0;
const TOP: f64 = 28.0;
const BOTTOM: f64 = 44.0;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

impl Plot {
    pub fn new(id: &str, title: &str, width: f64, height: f64, x: Axis, y: Axis) -> Self {
        Self {
            id: id.into(),
            title: title.into(),
            width,
            height,
            x,
            y,
            items: Vec::new(),
            legend: Vec::new(),
            legend_pos: LegendPos::TopRight,
        }
    }

    pub fn line(&mut self, pts: Vec<(f64, f64)>, style: Style) -> &mut Self {
        self.items.push(Item::Line(pts, style));
        self
    }
    pub fn points(&mut self, pts: Vec<(f64, f64)>, m: Marker, color: &str, size: f64) -> &mut Self {
        self.items.push(Item::Points(pts, m, color.into(), size));
        self
    }
    pub fn error_bars(&mut self, bars: Vec<(f64, f64, f64, f64)>, style: Style) -> &mut Self {
        self.items.push(Item::ErrorBars(bars, style));
        self
    }
    pub fn segments(&mut self, segs: Vec<[(f64, f64); 2]>, style: Style) -> &mut Self {
        self.items.push(Item::Segments(segs, style));
        self
    }
    pub fn text(&mut self, x: f64, y: f64, text: &str, color: &str) -> &mut Self {
        self.items.push(Item::Text(x, y, text.into(), color.into()));
        self
    }
    pub fn hline(&mut self, y: f64, style: Style) -> &mut Self {
        self.items.push(Item::HLine(y, style));
        self
    }
    /// Shade the x range [x0, x1] over the whole height (drawn before everything else).
    pub fn band(&mut self, x0: f64, x1: f64, fill: &str) -> &mut Self {
        self.items.insert(0, Item::Band(x0, x1, fill.into()));
        self
    }
    pub fn rect(&mut self, r: [f64; 4], style: Style) -> &mut Self {
        self.items.push(Item::Rect(r, style));
        self
    }
    pub fn legend_line(&mut self, text: &str, style: Style) -> &mut Self {
        self.legend.push(LegendEntry {
            text: text.into(),
            line: Some(style),
            marker: None,
        });
        self
    }
    pub fn legend_marker(&mut self, text: &str, m: Marker, color: &str) -> &mut Self {
        self.legend.push(LegendEntry {
            text: text.into(),
            line: None,
            marker: Some((m, color.into())),
        });
        self
    }

    fn px(&self, x: f64) -> f64 {
        LEFT + self.x.frac(x) * (self.width - LEFT - RIGHT)
    }
    fn py(&self, y: f64) -> f64 {
        self.height - BOTTOM - self.y.frac(y) * (self.height - TOP - BOTTOM)
    }
    fn ok(&self, x: f64, y: f64) -> bool {
        x.is_finite()
            && y.is_finite()
            && (self.x.scale == Scale::Linear || x > 0.0)
            && (self.y.scale == Scale::Log && y > 0.0 || self.y.scale == Scale::Linear)
    }

    /// The chart as an `<svg>` element.
    pub fn render(&self) -> String {
        let (w, h) = (self.width, self.height);
        let (x0, x1, y0, y1) = (LEFT, w - RIGHT, TOP, h - BOTTOM);
        let mut s = String::new();
        let _ = write!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="11" role="img" aria-label="{}">"#,
            esc(&self.title)
        );
        let _ = write!(
            s,
            r#"<defs><clipPath id="{}"><rect x="{x0}" y="{y0}" width="{}" height="{}"/></clipPath></defs>"#,
            esc(&self.id),
            x1 - x0,
            y1 - y0
        );
        let _ = write!(
            s,
            r##"<rect x="{x0}" y="{y0}" width="{}" height="{}" fill="#fff" stroke="#999"/>"##,
            x1 - x0,
            y1 - y0
        );
        // Grid and ticks.
        let (xmaj, xmin) = self.x.ticks();
        let (ymaj, ymin) = self.y.ticks();
        for v in &xmin {
            let p = self.px(*v);
            let _ = write!(
                s,
                r##"<line x1="{p:.1}" y1="{y1}" x2="{p:.1}" y2="{:.1}" stroke="#999"/>"##,
                y1 - 3.0
            );
        }
        for v in &ymin {
            let p = self.py(*v);
            let _ = write!(
                s,
                r##"<line x1="{x0}" y1="{p:.1}" x2="{:.1}" y2="{p:.1}" stroke="#999"/>"##,
                x0 + 3.0
            );
        }
        for (v, label) in &xmaj {
            let p = self.px(*v);
            let _ = write!(
                s,
                r##"<line x1="{p:.1}" y1="{y0}" x2="{p:.1}" y2="{y1}" stroke="#e4e4e4"/><line x1="{p:.1}" y1="{y1}" x2="{p:.1}" y2="{:.1}" stroke="#555"/><text x="{p:.1}" y="{:.1}" text-anchor="middle" fill="#333">{}</text>"##,
                y1 + 4.0,
                y1 + 16.0,
                esc(label)
            );
        }
        for (v, label) in &ymaj {
            let p = self.py(*v);
            let _ = write!(
                s,
                r##"<line x1="{x0}" y1="{p:.1}" x2="{x1}" y2="{p:.1}" stroke="#e4e4e4"/><line x1="{:.1}" y1="{p:.1}" x2="{x0}" y2="{p:.1}" stroke="#555"/><text x="{:.1}" y="{:.1}" text-anchor="end" fill="#333">{}</text>"##,
                x0 - 4.0,
                x0 - 6.0,
                p + 4.0,
                esc(label)
            );
        }
        let _ = write!(
            s,
            r##"<text x="{:.1}" y="{:.1}" text-anchor="middle" fill="#222">{}</text>"##,
            (x0 + x1) / 2.0,
            h - 8.0,
            esc(&self.x.label)
        );
        let _ = write!(
            s,
            r##"<text transform="translate(14 {:.1}) rotate(-90)" text-anchor="middle" fill="#222">{}</text>"##,
            (y0 + y1) / 2.0,
            esc(&self.y.label)
        );
        let _ = write!(
            s,
            r##"<text x="{x0}" y="18" font-size="12" font-weight="bold" fill="#222">{}</text>"##,
            esc(&self.title)
        );
        // Data, clipped to the plot area.
        let _ = write!(s, r#"<g clip-path="url(#{})">"#, esc(&self.id));
        for it in &self.items {
            self.item(&mut s, it);
        }
        s.push_str("</g>");
        self.legend_box(&mut s);
        s.push_str("</svg>");
        s
    }

    fn item(&self, s: &mut String, it: &Item) {
        match it {
            Item::Line(pts, st) => self.draw_line(s, pts, st),
            Item::Points(pts, m, color, size) => {
                for &(x, y) in pts {
                    if self.ok(x, y) {
                        s.push_str(&marker(*m, self.px(x), self.py(y), *size, color));
                    }
                }
            }
            Item::ErrorBars(bars, st) => {
                for &(x, _, lo, hi) in bars {
                    if self.ok(x, lo) && self.ok(x, hi) {
                        let (p, a, b) = (self.px(x), self.py(lo), self.py(hi));
                        let _ = write!(
                            s,
                            r#"<path d="M{p:.1} {a:.1}L{p:.1} {b:.1}M{:.1} {a:.1}L{:.1} {a:.1}M{:.1} {b:.1}L{:.1} {b:.1}" {}/>"#,
                            p - 3.0,
                            p + 3.0,
                            p - 3.0,
                            p + 3.0,
                            st.attrs()
                        );
                    }
                }
            }
            Item::Segments(segs, st) => self.draw_segments(s, segs, st),
            Item::Text(x, y, t, color) => {
                if self.ok(*x, *y) {
                    let _ = write!(
                        s,
                        r#"<text x="{:.1}" y="{:.1}" font-size="10" fill="{color}">{}</text>"#,
                        self.px(*x) + 5.0,
                        self.py(*y) - 4.0,
                        esc(t)
                    );
                }
            }
            Item::HLine(y, st) => {
                if self.ok(self.x.min, *y) {
                    let p = self.py(*y);
                    let _ = write!(
                        s,
                        r#"<path d="M{LEFT} {p:.1}L{:.1} {p:.1}" {}/>"#,
                        self.width - RIGHT,
                        st.attrs()
                    );
                }
            }
            Item::Band(a, b, fill) => {
                if self.ok(*a, self.y.max) && self.ok(*b, self.y.max) {
                    let (p0, p1) = (self.px(*a), self.px(*b));
                    let _ = write!(
                        s,
                        r#"<rect x="{:.1}" y="{TOP}" width="{:.1}" height="{:.1}" fill="{fill}" fill-opacity="0.7"/>"#,
                        p0.min(p1),
                        (p1 - p0).abs(),
                        self.height - TOP - BOTTOM
                    );
                }
            }
            Item::Rect([ax, ay, bx, by], st) => {
                if self.ok(*ax, *ay) && self.ok(*bx, *by) {
                    let (p0, p1) = (self.px(*ax), self.px(*bx));
                    let (q0, q1) = (self.py(*ay), self.py(*by));
                    let _ = write!(
                        s,
                        r#"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" {}/>"#,
                        p0.min(p1),
                        q0.min(q1),
                        (p1 - p0).abs(),
                        (q1 - q0).abs(),
                        st.attrs()
                    );
                }
            }
        }
    }

    /// A polyline through `pts`, split at gaps (non-finite or off-scale points), each run
    /// simplified.
    fn draw_line(&self, s: &mut String, pts: &[(f64, f64)], st: &Style) {
        let mut run: Vec<(f64, f64)> = Vec::new();
        let flush = |run: &mut Vec<(f64, f64)>, s: &mut String| {
            if run.len() >= 2 {
                let simple = simplify(run, 0.3);
                let mut d = String::new();
                for (k, (x, y)) in simple.iter().enumerate() {
                    let _ = write!(d, "{}{x:.1} {y:.1}", if k == 0 { "M" } else { "L" });
                }
                let _ = write!(
                    s,
                    r#"<path d="{d}" {} stroke-linejoin="round"/>"#,
                    st.attrs()
                );
            }
            run.clear();
        };
        for &(x, y) in pts {
            if self.ok(x, y) {
                run.push((self.px(x), self.py(y)));
            } else {
                flush(&mut run, s);
            }
        }
        flush(&mut run, s);
    }

    /// Line segments as one path, those with an end off the plot left out.
    fn draw_segments(&self, s: &mut String, segs: &[[(f64, f64); 2]], st: &Style) {
        let mut d = String::new();
        for [(ax, ay), (bx, by)] in segs {
            if self.ok(*ax, *ay) && self.ok(*bx, *by) {
                let _ = write!(
                    d,
                    "M{:.1} {:.1}L{:.1} {:.1}",
                    self.px(*ax),
                    self.py(*ay),
                    self.px(*bx),
                    self.py(*by)
                );
            }
        }
        if !d.is_empty() {
            let _ = write!(
                s,
                r#"<path d="{d}" {} stroke-linecap="round"/>"#,
                st.attrs()
            );
        }
    }

    fn legend_box(&self, s: &mut String) {
        if self.legend.is_empty() {
            return;
        }
        let chars = self
            .legend
            .iter()
            .map(|e| e.text.chars().count())
            .max()
            .unwrap_or(0) as f64;
        let (bw, bh) = (34.0 + 6.2 * chars, 6.0 + 15.0 * self.legend.len() as f64);
        let (bx, by) = match self.legend_pos {
            LegendPos::TopRight => (self.width - RIGHT - bw - 6.0, TOP + 6.0),
            LegendPos::BottomRight => (
                self.width - RIGHT - bw - 6.0,
                self.height - BOTTOM - bh - 6.0,
            ),
            LegendPos::TopLeft => (LEFT + 6.0, TOP + 6.0),
        };
        let _ = write!(
            s,
            r##"<rect x="{bx:.1}" y="{by:.1}" width="{bw:.1}" height="{bh:.1}" fill="#fff" fill-opacity="0.9" stroke="#bbb"/>"##
        );
        for (k, e) in self.legend.iter().enumerate() {
            let y = by + 13.0 + 15.0 * k as f64;
            if let Some(st) = &e.line {
                let _ = write!(
                    s,
                    r#"<path d="M{:.1} {:.1}L{:.1} {:.1}" {}/>"#,
                    bx + 5.0,
                    y - 4.0,
                    bx + 25.0,
                    y - 4.0,
                    st.attrs()
                );
            }
            if let Some((m, c)) = &e.marker {
                s.push_str(&marker(*m, bx + 15.0, y - 4.0, 4.0, c));
            }
            let _ = write!(
                s,
                r##"<text x="{:.1}" y="{y:.1}" fill="#222">{}</text>"##,
                bx + 30.0,
                esc(&e.text)
            );
        }
    }
}

/// A marker centred at pixel (x, y) of half-size `r`.
pub fn marker(m: Marker, x: f64, y: f64, r: f64, color: &str) -> String {
    match m {
        Marker::Circle => format!(
            r##"<circle cx="{x:.1}" cy="{y:.1}" r="{r:.1}" fill="{color}" stroke="#fff" stroke-width="0.8"/>"##
        ),
        Marker::Square => format!(
            r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{color}" stroke="#fff" stroke-width="0.8"/>"##,
            x - r,
            y - r,
            2.0 * r,
            2.0 * r
        ),
        Marker::Triangle => format!(
            r##"<path d="M{x:.1} {:.1}L{:.1} {:.1}L{:.1} {:.1}Z" fill="{color}" stroke="#fff" stroke-width="0.8"/>"##,
            y - 1.2 * r,
            x + 1.1 * r,
            y + 0.9 * r,
            x - 1.1 * r,
            y + 0.9 * r
        ),
        Marker::Diamond => format!(
            r##"<path d="M{x:.1} {:.1}L{:.1} {y:.1}L{x:.1} {:.1}L{:.1} {y:.1}Z" fill="{color}" stroke="#fff" stroke-width="0.8"/>"##,
            y - 1.3 * r,
            x + 1.3 * r,
            y + 1.3 * r,
            x - 1.3 * r
        ),
        Marker::Cross => format!(
            r##"<path d="M{:.1} {:.1}L{:.1} {:.1}M{:.1} {:.1}L{:.1} {:.1}" stroke="{color}" stroke-width="1.6"/>"##,
            x - r,
            y - r,
            x + r,
            y + r,
            x - r,
            y + r,
            x + r,
            y - r
        ),
    }
}

/// Ramer–Douglas–Peucker in pixel space: drop points within `tol` pixels of the chord.
pub fn simplify(pts: &[(f64, f64)], tol: f64) -> Vec<(f64, f64)> {
    if pts.len() < 3 {
        return pts.to_vec();
    }
    let mut keep = vec![false; pts.len()];
    keep[0] = true;
    keep[pts.len() - 1] = true;
    let mut stack = vec![(0, pts.len() - 1)];
    while let Some((a, b)) = stack.pop() {
        let (ax, ay) = pts[a];
        let (bx, by) = pts[b];
        let (dx, dy) = (bx - ax, by - ay);
        let len = (dx * dx + dy * dy).sqrt();
        let (mut far, mut dist) = (0, 0.0);
        for (k, &(px, py)) in pts.iter().enumerate().take(b).skip(a + 1) {
            let d = if len > 0.0 {
                ((px - ax) * dy - (py - ay) * dx).abs() / len
            } else {
                ((px - ax).powi(2) + (py - ay).powi(2)).sqrt()
            };
            if d > dist {
                (far, dist) = (k, d);
            }
        }
        if dist > tol {
            keep[far] = true;
            stack.push((a, far));
            stack.push((far, b));
        }
    }
    pts.iter()
        .zip(keep)
        .filter_map(|(p, k)| k.then_some(*p))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_ticks_are_round_and_cover_the_axis() {
        let (t, _) = Axis::linear("", 0.013, 0.47).ticks();
        let v: Vec<&str> = t.iter().map(|x| x.1.as_str()).collect();
        assert_eq!(v, ["0.1", "0.2", "0.3", "0.4"]);
        let (t, _) = Axis::linear("", -2.0, 2.0).ticks();
        assert_eq!(
            t.iter().map(|x| x.1.as_str()).collect::<Vec<_>>(),
            ["-2", "-1", "0", "1", "2"]
        );
    }

    #[test]
    fn log_ticks_label_decades_and_mark_minors() {
        let (major, minor) = Axis::log("", 0.05, 10.0).ticks();
        let v: Vec<&str> = major.iter().map(|x| x.1.as_str()).collect();
        assert_eq!(v, ["0.05", "0.1", "0.2", "0.5", "1", "2", "5", "10"]);
        assert!(minor.contains(&0.3) || minor.iter().any(|m| (m - 0.3).abs() < 1e-12));
        let (major, _) = Axis::log("", 1e-3, 1e3).ticks();
        assert_eq!(major.len(), 7);
    }

    #[test]
    fn log_axis_maps_decades_evenly() {
        let a = Axis::log("", 0.1, 10.0);
        assert!((a.frac(1.0) - 0.5).abs() < 1e-12);
        assert!((a.frac(0.1)).abs() < 1e-12 && (a.frac(10.0) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn simplify_keeps_corners_and_drops_collinear_points() {
        let mut pts: Vec<(f64, f64)> = (0..=100).map(|i| (i as f64, 0.0)).collect();
        pts.extend((1..=100).map(|i| (100.0, i as f64)));
        let s = simplify(&pts, 0.3);
        assert_eq!(s, [(0.0, 0.0), (100.0, 0.0), (100.0, 100.0)]);
    }

    #[test]
    fn render_is_svg_with_clipped_data_and_escaped_text() {
        let mut p = Plot::new(
            "t1",
            "a < b",
            300.0,
            200.0,
            Axis::linear("x", 0.0, 1.0),
            Axis::log("y", 1.0, 100.0),
        );
        p.line(
            vec![(0.0, 1.0), (0.5, f64::NAN), (0.6, 10.0), (1.0, 100.0)],
            Style::solid("#c00", 1.5),
        )
        .points(vec![(0.5, 10.0), (0.5, -1.0)], Marker::Circle, "#00c", 3.0)
        .legend_line("fit", Style::solid("#c00", 1.5));
        let s = p.render();
        assert!(s.starts_with("<svg") && s.ends_with("</svg>"));
        assert!(s.contains("a &lt; b"));
        assert!(s.contains(r#"clip-path="url(#t1)""#));
        // The NaN splits the line: one two-point run survives, the first point is alone.
        assert_eq!(
            s.matches("stroke=\"#c00\"").count(),
            2,
            "one path and the legend"
        );
        // The negative y is off a log axis: one circle only.
        assert_eq!(s.matches("<circle").count(), 1);
    }

    #[test]
    fn numbers_are_short() {
        assert_eq!(fmt_num(0.05), "0.05");
        assert_eq!(fmt_num(45000.0), "45000");
        assert_eq!(fmt_num(1.5), "1.5");
        // Set points of a proposal: a rounded level shows its three figures, a logged end
        // at most four.
        assert_eq!(
            [0.13, 87.5, 0.0524, 0.052_345_6, 350.0, 1234.56].map(fmt_num),
            ["0.13", "87.5", "0.0524", "0.05235", "350", "1235"]
        );
        assert_eq!(fmt_num(2.0e-7), "2.0e-7");
    }
}
