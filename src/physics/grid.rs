//! The 1-D domain: entry free span, wrap, exit free span, on a uniform or graded grid.
//!
//! x runs along the web from 0 to L. The wrap occupies [x_C, x_D] with x_D − x_C = Rθ.
//! Reference path is the *string path* (straight spans tangent to the roller plus the
//! wrapped arc); δ(x) is the roller's distance from that path: 0 on the wrap and
//! sqrt(R² + s²) − R on the spans, s being the distance to the nearer tangency point.
//!
//! **Nodes.** A uniform grid puts nodes at x_i = i·Δx. A graded grid is a smooth
//! coordinate mapping x = X(ξ) with ξ uniform: the local spacing h(x) = X'(ξ) is the finest
//! spacing h₀ at the two tangency points, where the web leaves the string path and the
//! air film is drawn in and squeezed out (over 99 % of the discretisation error of a
//! uniform grid arises within a few mm of them), and grows smoothly away from them:
//!
//!   h(x) = h_max · tanh((h₀ + γ·D(x)) / h_max),
//!   D = −ℓ ln(e^{−d_C/ℓ} + e^{−d_D/ℓ}),   d_C = sqrt((x − x_C)² + ℓ²) − ℓ  (same for D),
//!
//! a smooth distance to the nearer tangency point. Neighbouring spacings differ by the
//! factor ≈ 1 + γ, so the stencils of `system.rs` (which use the actual node positions)
//! stay second order: the nonuniformity term of a three-point difference is
//! (h_{i+½} − h_{i−½}) u''' /3 = O(γ h²). The mapping must be smooth over many cells,
//! not just continuous: the bending term differentiates the second-difference error
//! twice more, so a kink in h(x) (the plain distance |x − x_C|, or the switch between
//! the two tangency points at mid-wrap) leaves an O(γ/h) error that grows under
//! refinement. The smoothing length ℓ (4 mm) removes both kinks.
//! [`Grading::from_tolerance`](super::params::Grading::from_tolerance) chooses γ and h_max
//! from a stated accuracy target.
//!
//! **Control volumes.** Node i owns [x_{i−½}, x_{i+½}] (face midpoints; half cells at
//! the ends); `volume[i]` is its width and `wrap_fraction[i]` the part of it on the wrap,
//! so loads defined "on the wrap only" integrate to exactly their continuous value
//! (Σ (T/R)·frac·vol = Tθ).

use super::params::{Grading, Numerics, Roller, Web};

/// Shortest free span (m) regardless of bending length (model notes).
pub const MIN_FREE_SPAN: f64 = 25e-3;
/// Free spans are at least this many bending lengths long.
pub const SPAN_BENDING_LENGTHS: f64 = 6.0;

#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Number of nodes.
    pub n: usize,
    /// Node positions (m), increasing from 0.
    pub x: Vec<f64>,
    /// Finest spacing (m): the requested grid spacing.
    pub dx_min: f64,
    /// Entry tangency x_C (m).
    pub x_entry: f64,
    /// Exit tangency x_D (m).
    pub x_exit: f64,
    /// Face spacings x_{i+1} − x_i (m), n − 1 values.
    pub face: Vec<f64>,
    /// Control-volume width of each node (m).
    pub volume: Vec<f64>,
    /// Roller distance from the reference path at each node (m).
    pub delta: Vec<f64>,
    /// Fraction of each node's control volume that lies on the wrap.
    pub wrap_fraction: Vec<f64>,
}

/// Smooth distance (m) to the nearer of two points a < b, smoothed over ℓ; never
/// negative.
fn smooth_distance(x: f64, a: f64, b: f64, l: f64) -> f64 {
    let d = |s: f64| (s * s + l * l).sqrt() - l;
    let (da, db) = (d(x - a), d(x - b));
    let m = da.min(db);
    // −ℓ ln(e^{−da/ℓ} + e^{−db/ℓ}), shifted by the smaller distance to stay finite.
    let soft = m - l * ((-(da - m) / l).exp() + (-(db - m) / l).exp()).ln();
    soft.max(0.0)
}

impl Grid {
    /// Build the grid for a web wrapped on `roller`, with spans sized for the lowest
    /// tension `t_min` (N/m) the grid will serve.
    pub fn build(roller: &Roller, web: &Web, t_min: f64, numerics: &Numerics) -> Self {
        let b = web.bending_length(t_min);
        let span = numerics.span_factor * MIN_FREE_SPAN.max(SPAN_BENDING_LENGTHS * b);
        let h0 = numerics.grid_spacing;
        let wrap = roller.wrap_length();
        let (x_entry, x_exit) = (span, span + wrap);
        let length = 2.0 * span + wrap;
        let x: Vec<f64> = match numerics.grading {
            Grading::Uniform => {
                let n = (length / h0).ceil() as usize + 1;
                (0..n).map(|i| i as f64 * h0).collect()
            }
            Grading::Graded {
                growth,
                max_spacing,
                smoothing,
            } => {
                // March the mapping with the midpoint rule: x_{i+1} = x_i + h(x_i + h/2).
                // The last node lands at or beyond L: the exit span is at least as long as
                // asked.
                let h_max = max_spacing.max(h0);
                let h = |x: f64| {
                    let d = smooth_distance(x, x_entry, x_exit, smoothing);
                    h_max * ((h0 + growth * d) / h_max).tanh()
                };
                let mut x = vec![0.0];
                let mut xi = 0.0;
                while xi < length {
                    let half = h(xi);
                    xi += h(xi + 0.5 * half);
                    x.push(xi);
                }
                x
            }
        };
        Self::from_nodes(roller, x, h0, x_entry, x_exit)
    }

    fn from_nodes(roller: &Roller, x: Vec<f64>, h0: f64, x_entry: f64, x_exit: f64) -> Self {
        let n = x.len();
        let r = roller.radius;
        let face: Vec<f64> = x.windows(2).map(|w| w[1] - w[0]).collect();
        let mut delta = Vec::with_capacity(n);
        let mut volume = Vec::with_capacity(n);
        let mut wrap_fraction = Vec::with_capacity(n);
        for i in 0..n {
            let xi = x[i];
            let s = if xi < x_entry {
                x_entry - xi
            } else if xi > x_exit {
                xi - x_exit
            } else {
                0.0
            };
            // sqrt(R² + s²) − R written to avoid cancellation for s ≪ R.
            delta.push(s * s / ((r * r + s * s).sqrt() + r));
            let lo = if i == 0 { xi } else { xi - 0.5 * face[i - 1] };
            let hi = if i + 1 == n { xi } else { xi + 0.5 * face[i] };
            let vol = hi - lo;
            volume.push(vol);
            let on = (hi.min(x_exit) - lo.max(x_entry)).max(0.0);
            wrap_fraction.push(if vol > 0.0 {
                (on / vol).clamp(0.0, 1.0)
            } else {
                0.0
            });
        }
        Self {
            n,
            x,
            dx_min: h0,
            x_entry,
            x_exit,
            face,
            volume,
            delta,
            wrap_fraction,
        }
    }

    /// Position of node i (m).
    #[inline]
    pub fn x(&self, i: usize) -> f64 {
        self.x[i]
    }

    /// Domain length L (m).
    pub fn length(&self) -> f64 {
        self.x[self.n - 1]
    }

    /// Mid-wrap position (m).
    pub fn x_mid(&self) -> f64 {
        0.5 * (self.x_entry + self.x_exit)
    }

    /// Index of the last node at or before x.
    pub fn node_at_or_before(&self, x: f64) -> usize {
        match self.x.binary_search_by(|v| v.total_cmp(&x)) {
            Ok(i) => i,
            Err(0) => 0,
            Err(i) => i - 1,
        }
    }

    /// Linear interpolation of nodal values `v` at position x.
    pub fn interpolate(&self, v: &[f64], x: f64) -> f64 {
        let x = x.clamp(0.0, self.length());
        let i = self.node_at_or_before(x).min(self.n - 2);
        let t = (x - self.x[i]) / self.face[i];
        v[i] * (1.0 - t) + v[i + 1] * t
    }

    /// Trapezoidal integral of nodal values over the domain.
    pub fn integrate(&self, v: &[f64]) -> f64 {
        self.face
            .iter()
            .enumerate()
            .map(|(f, h)| 0.5 * h * (v[f] + v[f + 1]))
            .sum()
    }

    /// Length of the wrap covered by nodes where `pred` holds (control-volume weighted).
    pub fn wrap_length_where(&self, pred: impl Fn(usize) -> bool) -> f64 {
        let n = self.n;
        (0..n)
            .zip(self.wrap_fraction[..n].iter().zip(&self.volume[..n]))
            .filter(|(i, _)| pred(*i))
            .map(|(_, (f, v))| f * v)
            .sum::<f64>()
            + 0.0 // an empty sum is −0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fig2() -> (Roller, Web) {
        (
            Roller::try_new(0.0508, std::f64::consts::FRAC_PI_2).unwrap(),
            Web::try_new(10e-6, 4.83e9, 0.3, 0.0, 0.75).unwrap(),
        )
    }

    #[test]
    fn wrap_fractions_integrate_to_wrap_length() {
        let (roller, web) = fig2();
        for grading in [
            Grading::Uniform,
            Grading::from_tolerance(1e-4, 25e-6),
            Grading::from_tolerance(3e-4, 50e-6),
        ] {
            let num = Numerics {
                grading,
                ..Default::default()
            };
            let g = Grid::build(&roller, &web, 175.0, &num);
            let len = g.wrap_length_where(|_| true);
            assert!(
                (len - roller.wrap_length()).abs() < 1e-12,
                "{grading:?}: {len}"
            );
            let total: f64 = g.volume.iter().sum();
            assert!((total - g.length()).abs() < 1e-12);
            // Span δ against the exact chord geometry 5 mm before the entry tangency.
            let i = g.node_at_or_before(g.x_entry - 5e-3);
            let s = g.x_entry - g.x(i);
            let exact = (0.0508f64.powi(2) + s * s).sqrt() - 0.0508;
            assert!((g.delta[i] - exact).abs() < 1e-15);
            assert_eq!(g.delta[g.node_at_or_before(g.x_mid())], 0.0);
            // Spans at least as long as asked.
            assert!(g.length() >= g.x_exit + g.x_entry - 1e-12);
        }
    }

    #[test]
    fn graded_grid_is_a_smooth_mapping_with_the_finest_spacing_at_tangency() {
        let (roller, web) = fig2();
        let num = Numerics {
            grading: Grading::Graded {
                growth: 0.05,
                max_spacing: 400e-6,
                smoothing: 1e-3,
            },
            ..Default::default()
        };
        let g = Grid::build(&roller, &web, 175.0, &num);
        let h0 = num.grid_spacing;
        let fmin = g.face.iter().cloned().fold(f64::INFINITY, f64::min);
        let fmax = g.face.iter().cloned().fold(0.0, f64::max);
        assert!(fmin <= h0 && fmin > 0.99 * h0, "finest {fmin}");
        assert!(fmax <= 400e-6 && fmax > 0.95 * 400e-6, "coarsest {fmax}");
        // The finest faces sit at the tangency points.
        for xt in [g.x_entry, g.x_exit] {
            let i = g.node_at_or_before(xt);
            assert!(g.face[i] < 1.001 * h0, "face at tangency {}", g.face[i]);
        }
        // Neighbouring spacings differ by at most the growth factor: a smooth mapping.
        let worst = g
            .face
            .windows(2)
            .map(|w| (w[1] / w[0]).max(w[0] / w[1]) - 1.0)
            .fold(0.0, f64::max);
        assert!(worst < 0.05 * 1.01, "spacing ratio {worst}");
        // And the ratio itself varies smoothly: it changes by a small fraction of the
        // growth from one cell to the next (no kink at the tangency points or mid-wrap).
        let ratios: Vec<f64> = g.face.windows(2).map(|w| w[1] / w[0]).collect();
        let jump = ratios
            .windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .fold(0.0, f64::max);
        assert!(jump < 0.2 * 0.05, "ratio jumps by {jump}");
        let uniform = Grid::build(&roller, &web, 175.0, &Numerics::default().uniform());
        assert!(g.n * 3 < uniform.n, "{} vs {} nodes", g.n, uniform.n);
    }
}
