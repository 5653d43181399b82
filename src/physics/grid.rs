//! The 1-D domain: entry free span, wrap, exit free span, on a uniform grid.
//!
//! x runs along the web from 0 to L. The wrap occupies [x_C, x_D] with x_D − x_C = Rθ.
//! Reference path is the *string path* (straight spans tangent to the roller plus the
//! wrapped arc); δ(x) is the roller's distance from that path: 0 on the wrap and
//! sqrt(R² + s²) − R on the spans, s being the distance to the nearer tangency point.
//! Each node i owns the control volume [x_i − Δx/2, x_i + Δx/2]; `wrap_fraction[i]` is the
//! part of that volume lying on the wrap, so loads defined "on the wrap only" integrate to
//! exactly their continuous value (Σ (T/R)·frac·Δx = Tθ).

use super::params::{Numerics, Roller, Web};

/// Shortest free span (m) regardless of bending length (model notes).
pub const MIN_FREE_SPAN: f64 = 25e-3;
/// Free spans are at least this many bending lengths long.
pub const SPAN_BENDING_LENGTHS: f64 = 6.0;

#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Number of nodes.
    pub n: usize,
    /// Grid spacing Δx (m).
    pub dx: f64,
    /// Entry tangency x_C (m).
    pub x_entry: f64,
    /// Exit tangency x_D (m).
    pub x_exit: f64,
    /// Roller distance from the reference path at each node (m).
    pub delta: Vec<f64>,
    /// Fraction of each node's control volume that lies on the wrap.
    pub wrap_fraction: Vec<f64>,
}

impl Grid {
    /// Build the grid for a web wrapped on `roller`, with spans sized for the lowest
    /// tension `t_min` (N/m) the grid will serve.
    pub fn build(roller: &Roller, web: &Web, t_min: f64, numerics: &Numerics) -> Self {
        let b = web.bending_length(t_min);
        let span = numerics.span_factor * MIN_FREE_SPAN.max(SPAN_BENDING_LENGTHS * b);
        let dx = numerics.grid_spacing;
        let wrap = roller.wrap_length();
        let n = ((2.0 * span + wrap) / dx).ceil() as usize + 1;
        let x_entry = span;
        let x_exit = span + wrap;
        let r = roller.radius;
        let mut delta = Vec::with_capacity(n);
        let mut wrap_fraction = Vec::with_capacity(n);
        for i in 0..n {
            let x = i as f64 * dx;
            let s = if x < x_entry {
                x_entry - x
            } else if x > x_exit {
                x - x_exit
            } else {
                0.0
            };
            // sqrt(R² + s²) − R written to avoid cancellation for s ≪ R.
            delta.push(s * s / ((r * r + s * s).sqrt() + r));
            let lo = (x - 0.5 * dx).max(x_entry);
            let hi = (x + 0.5 * dx).min(x_exit);
            wrap_fraction.push(((hi - lo) / dx).clamp(0.0, 1.0));
        }
        Self {
            n,
            dx,
            x_entry,
            x_exit,
            delta,
            wrap_fraction,
        }
    }

    /// Position of node i (m).
    #[inline]
    pub fn x(&self, i: usize) -> f64 {
        i as f64 * self.dx
    }

    /// Domain length L (m).
    pub fn length(&self) -> f64 {
        (self.n - 1) as f64 * self.dx
    }

    /// Mid-wrap position (m).
    pub fn x_mid(&self) -> f64 {
        0.5 * (self.x_entry + self.x_exit)
    }

    /// Linear interpolation of nodal values `v` at position x.
    pub fn interpolate(&self, v: &[f64], x: f64) -> f64 {
        let s = (x / self.dx).clamp(0.0, (self.n - 1) as f64);
        let i = (s.floor() as usize).min(self.n - 2);
        let t = s - i as f64;
        v[i] * (1.0 - t) + v[i + 1] * t
    }

    /// Trapezoidal integral of nodal values over the domain.
    pub fn integrate(&self, v: &[f64]) -> f64 {
        let inner: f64 = v[1..self.n - 1].iter().sum();
        (inner + 0.5 * (v[0] + v[self.n - 1])) * self.dx
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_fractions_integrate_to_wrap_length() {
        let roller = Roller::try_new(0.0508, std::f64::consts::FRAC_PI_2).unwrap();
        let web = Web::try_new(10e-6, 4.83e9, 0.3, 0.0, 0.75).unwrap();
        let g = Grid::build(&roller, &web, 175.0, &Numerics::default());
        let len: f64 = g.wrap_fraction.iter().sum::<f64>() * g.dx;
        assert!((len - roller.wrap_length()).abs() < 1e-12, "{len}");
        // Span δ against the exact chord geometry at s = 5 mm.
        let i = ((g.x_entry - 5e-3) / g.dx).round() as usize;
        let s = g.x_entry - g.x(i);
        let exact = (0.0508f64.powi(2) + s * s).sqrt() - 0.0508;
        assert!((g.delta[i] - exact).abs() < 1e-15);
        assert_eq!(g.delta[g.n / 2], 0.0);
    }
}
