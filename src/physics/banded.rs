//! Banded matrix storage and structure-aware factorisations.
//!
//! Storage follows LAPACK's `gbtrf` convention: column-major, leading dimension
//! `2·kl + ku + 1`, element A(i, j) stored at row `kl + ku + i − j` of column j.
//! The extra `kl` rows hold the fill-in that row interchanges create.
//!
//! `factor` picks the cheapest factorisation the matrix allows and falls back when it
//! is not safe:
//! - a matrix declared symmetric (positive definite expected, e.g. the quiescent web
//!   system) gets an LDLᵀ factorisation on its lower band, no pivoting: it is accepted
//!   when every pivot d_j is positive and not tiny against the row's original scale;
//! - a general matrix is first eliminated without row interchanges (U keeps bandwidth
//!   ku, the back substitution sweeps ku columns instead of kl + ku), accepted when every
//!   pivot is finite and at least [`PIVOT_TOLERANCE`] times the largest original entry of
//!   its row (a pivot far below its row's scale means cancellation and growth);
//! - otherwise, LU with partial pivoting as LAPACK `gbtf2` (the fallback), from a copy
//!   of the matrix taken before the first attempt. Fallbacks are counted
//!   ([`FactorCounts`]).
//!
//! Nothing here knows about physics; `newton.rs` is the only caller in the solver.

use thiserror::Error;

/// Failure of the factorisation.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum BandedError {
    /// A zero pivot in column `column`: the matrix is singular to working precision.
    #[error("singular banded matrix: zero pivot in column {column}")]
    Singular { column: usize },
}

/// A pivot of an unpivoted factorisation smaller than this times the largest original
/// entry of its row is rejected (the partially pivoted LU is used instead).
pub const PIVOT_TOLERANCE: f64 = 1e-8;

/// Which factorisation `factor` used last.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FactorKind {
    /// LU without row interchanges.
    Unpivoted,
    /// LU with partial pivoting (gbtf2).
    Pivoted,
    /// LDLᵀ of a symmetric matrix.
    Ldlt,
}

/// How often each factorisation ran (cumulative over the matrix's life).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FactorCounts {
    pub unpivoted: u64,
    pub ldlt: u64,
    /// Pivoted LU after the structure-aware factorisation was rejected.
    pub pivoted_fallbacks: u64,
    /// Pivoted LU requested directly (`force_pivoting`).
    pub pivoted: u64,
}

/// What the assembly knows of where a band's nonzeros lie, for the elimination without
/// interchanges (it creates no fill left of a row's first nonzero or above a column's
/// first nonzero, so the entries outside a declared envelope stay zero).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Envelope {
    /// Any band entry may be nonzero.
    Band,
    /// A (6, 6) band whose rows repeat with period 3 where, fill included, column j's
    /// multipliers lie in rows j + 1 ..= j + 3 and j + `far[j % 3]` and row j of U in
    /// columns j + 1 ..= j + 3 and j + `far[j % 3]` (the coupled system with the groove
    /// pressure solved has far = [5, 4, 6]: 48 multiply-adds per three columns where the
    /// band has 108).
    Stride3 { far: [usize; 3] },
}

/// Square banded matrix with `kl` sub- and `ku` super-diagonals.
#[derive(Debug, Clone)]
pub struct BandMatrix {
    n: usize,
    kl: usize,
    ku: usize,
    ld: usize,
    data: Vec<f64>,
    /// Copy of `data` taken before an unpivoted attempt, for the fallback.
    backup: Vec<f64>,
    /// Largest |entry| of each row before factorisation (pivot-size check).
    row_scale: Vec<f64>,
    /// Every row's scale was set by the assembly since its entries were last written
    /// ([`BandMatrix::set_band_row_scaled`], [`BandMatrix::set_row_scale`] and
    /// [`BandMatrix::mark_row_scales_set`]): the factorisation need not compute them.
    row_scales_set: bool,
    /// Declared symmetric: factor by LDLᵀ.
    symmetric: bool,
    /// Skip the structure-aware attempt (benchmarks and tests of the fallback).
    pub force_pivoting: bool,
    /// Declared by the assembly ([`BandMatrix::declare_envelope`]).
    envelope: Envelope,
    kind: FactorKind,
    pub counts: FactorCounts,
    pivots: Vec<usize>,
    /// 1/U(j, j) after factorisation: back substitution multiplies instead of dividing,
    /// which takes the division latency off its serial dependency chain.
    inv_diag: Vec<f64>,
    /// Upper bandwidth of U after factorisation: ku when pivoting swapped no rows (the
    /// usual case here), up to kl + ku otherwise. The back substitution loops over it.
    u_width: usize,
    factored: bool,
}

impl BandMatrix {
    /// A zero matrix of order `n`.
    pub fn zeros(n: usize, kl: usize, ku: usize) -> Self {
        let ld = 2 * kl + ku + 1;
        Self {
            n,
            kl,
            ku,
            ld,
            data: vec![0.0; ld * n],
            backup: Vec::new(),
            row_scale: vec![0.0; n],
            row_scales_set: false,
            symmetric: false,
            force_pivoting: false,
            envelope: Envelope::Band,
            kind: FactorKind::Pivoted,
            counts: FactorCounts::default(),
            pivots: vec![0; n],
            inv_diag: vec![0.0; n],
            u_width: kl + ku,
            factored: false,
        }
    }

    /// A zero symmetric matrix of half-bandwidth `k` (both triangles are stored and must
    /// be assembled; the LDLᵀ factorisation reads the lower one).
    pub fn zeros_symmetric(n: usize, k: usize) -> Self {
        let mut m = Self::zeros(n, k, k);
        m.symmetric = true;
        m
    }

    pub fn is_symmetric(&self) -> bool {
        self.symmetric
    }

    /// The factorisation the last `factor` used.
    pub fn factor_kind(&self) -> FactorKind {
        self.kind
    }

    pub fn order(&self) -> usize {
        self.n
    }

    pub fn bandwidths(&self) -> (usize, usize) {
        (self.kl, self.ku)
    }

    /// Upper bandwidth of U after `factor` (ku without row interchanges).
    pub fn upper_bandwidth(&self) -> usize {
        self.u_width
    }

    /// Reset to zero (keeps the allocation).
    pub fn clear(&mut self) {
        self.data.iter_mut().for_each(|v| *v = 0.0);
        self.factored = false;
        self.row_scales_set = false;
    }

    #[inline]
    fn idx(&self, i: usize, j: usize) -> usize {
        j * self.ld + self.kl + self.ku + i - j
    }

    /// True when (i, j) lies inside the declared band.
    #[inline]
    pub fn in_band(&self, i: usize, j: usize) -> bool {
        i < self.n && j < self.n && i + self.ku >= j && j + self.kl >= i
    }

    /// A(i, j) = v. Panics (a programming error) outside the declared band.
    #[inline]
    pub fn set(&mut self, i: usize, j: usize, v: f64) {
        debug_assert!(self.in_band(i, j), "({i},{j}) outside band");
        let k = self.idx(i, j);
        self.data[k] = v;
        self.row_scales_set = false;
    }

    /// Row `row` of a (KL, KU) band matrix at once: `v[k]` is A(row, row − KL + k). The
    /// row must lie away from both ends (row ≥ KL, row + KU < n).
    #[inline]
    pub fn set_band_row<const KL: usize, const KU: usize>(&mut self, row: usize, v: &[f64]) {
        debug_assert!(self.kl == KL && self.ku == KU && row >= KL && row + KU < self.n);
        // A(row, c) sits at c·ld + kl + ku + row − c = c·(ld − 1) + kl + ku + row.
        let step = self.ld - 1;
        let base = (row - KL) * step + KL + KU + row;
        let last = base + (KL + KU) * step;
        assert!(last < self.data.len() && v.len() > KL + KU);
        for k in 0..KL + KU + 1 {
            // SAFETY: base + k·step ≤ last < data.len() (asserted), k ≤ KL + KU < v.len().
            unsafe {
                *self.data.get_unchecked_mut(base + k * step) = *v.get_unchecked(k);
            }
        }
        self.row_scales_set = false;
    }

    /// [`BandMatrix::set_band_row`], also setting the row's scale max |v| (as the
    /// factorisation would compute it from the stored row).
    #[inline(always)]
    pub fn set_band_row_scaled<const KL: usize, const KU: usize>(&mut self, row: usize, v: &[f64]) {
        debug_assert!(self.kl == KL && self.ku == KU && row >= KL && row + KU < self.n);
        let step = self.ld - 1;
        let base = (row - KL) * step + KL + KU + row;
        let last = base + (KL + KU) * step;
        assert!(last < self.data.len() && v.len() > KL + KU && row < self.row_scale.len());
        let mut scale = 0.0f64;
        for k in 0..KL + KU + 1 {
            // SAFETY: base + k·step ≤ last < data.len() (asserted), k ≤ KL + KU < v.len().
            unsafe {
                let a = *v.get_unchecked(k);
                *self.data.get_unchecked_mut(base + k * step) = a;
                let a = a.abs();
                if a > scale {
                    scale = a;
                }
            }
        }
        self.row_scale[row] = scale;
    }

    /// (The row scales the assembly set, if it marked them, and those computed from the
    /// stored matrix.)
    #[cfg(test)]
    pub(crate) fn row_scales_assembled_and_computed(&mut self) -> (Option<Vec<f64>>, Vec<f64>) {
        let assembled = self.row_scales_set.then(|| self.row_scale.clone());
        self.compute_row_scale();
        (assembled, self.row_scale.clone())
    }

    /// The scale (largest |entry|) of a row the assembly wrote entry by entry.
    #[inline]
    pub fn set_row_scale(&mut self, row: usize, scale: f64) {
        self.row_scale[row] = scale;
    }

    /// Where the nonzeros of the assembled matrix lie (kept until declared again). An
    /// [`Envelope::Stride3`] requires a (6, 6) band; in debug builds the factorisation
    /// checks that no entry outside it is nonzero.
    pub fn declare_envelope(&mut self, envelope: Envelope) {
        assert!(
            matches!(envelope, Envelope::Band) || (self.kl, self.ku) == (6, 6),
            "a Stride3 envelope needs a (6, 6) band"
        );
        self.envelope = envelope;
    }

    /// True when every nonzero entry of the (unfactored) matrix lies inside its declared
    /// envelope.
    pub fn within_envelope(&self) -> bool {
        let Envelope::Stride3 { far } = self.envelope else {
            return true;
        };
        let inside = |i: usize, j: usize| {
            let (lo, hi) = (i.min(j), i.max(j));
            let d = hi - lo;
            d <= 3 || d == far[lo % 3]
        };
        (0..self.n).all(|i| {
            (i.saturating_sub(self.kl)..=(i + self.ku).min(self.n - 1))
                .all(|j| inside(i, j) || self.data[self.idx(i, j)] == 0.0)
        })
    }

    /// The assembly has set every row's scale after writing it: the next factorisation
    /// uses them instead of scanning the matrix. Any later write clears this.
    pub fn mark_row_scales_set(&mut self) {
        self.row_scales_set = true;
    }

    /// A(i, j) += v. Panics (a programming error) outside the declared band.
    #[inline]
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        debug_assert!(self.in_band(i, j), "({i},{j}) outside band");
        let k = self.idx(i, j);
        self.data[k] += v;
        self.row_scales_set = false;
    }

    /// A(i, j), zero outside the band. Valid before factorisation.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        if self.in_band(i, j) {
            self.data[self.idx(i, j)]
        } else {
            0.0
        }
    }

    /// y = A·x (before factorisation).
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        for (i, yi) in y.iter_mut().enumerate().take(self.n) {
            let lo = i.saturating_sub(self.kl);
            let hi = (i + self.ku).min(self.n - 1);
            *yi = (lo..=hi).map(|j| self.data[self.idx(i, j)] * x[j]).sum();
        }
    }

    /// Factor in place: LDLᵀ (symmetric) or unpivoted LU, falling back to LU with
    /// partial pivoting when the pivot check fails (see the module doc). Keeps a copy of
    /// the matrix for the fallback; [`BandMatrix::factor_with_refill`] avoids the copy.
    pub fn factor(&mut self) -> Result<(), BandedError> {
        let mut backup = std::mem::take(&mut self.backup);
        backup.clone_from(&self.data);
        let r = self.factor_with_refill(|m| m.data.copy_from_slice(&backup));
        self.backup = backup;
        r
    }

    /// As [`BandMatrix::factor`], but when the structure-aware factorisation is rejected
    /// the matrix is rebuilt by `refill` (e.g. assembled again) before the pivoted LU: no
    /// copy of the matrix on the common path.
    pub fn factor_with_refill(
        &mut self,
        refill: impl FnOnce(&mut BandMatrix),
    ) -> Result<(), BandedError> {
        if !self.force_pivoting {
            if self.symmetric && self.kl == self.ku {
                // For LDLᵀ the scale of a pivot is its original diagonal (d_j ≤ a_jj for a
                // positive definite matrix; d_j ≪ a_jj is cancellation).
                let kv = self.kl + self.ku;
                for j in 0..self.n {
                    self.row_scale[j] = self.data[j * self.ld + kv].abs();
                }
            } else if !self.row_scales_set {
                self.compute_row_scale();
            }
            self.row_scales_set = false;
            debug_assert!(self.within_envelope(), "a nonzero outside the envelope");
            // Some(k): factored, 1/U(j, j) already stored for the columns j < k.
            let (n, scale, inv) = (self.n, &self.row_scale, &mut self.inv_diag);
            let done = if self.symmetric && self.kl == self.ku {
                match self.kl {
                    2 => factor_ldlt_k::<2, 3>(n, &mut self.data, scale, inv),
                    _ => factor_ldlt(n, self.kl, self.ld, &mut self.data, scale).then_some(0),
                }
            } else {
                match (self.kl, self.ku) {
                    (4, 4) => factor_unpivoted_window::<4, 5>(n, &mut self.data, scale, inv),
                    (6, 6) if self.envelope == (Envelope::Stride3 { far: [5, 4, 6] }) => {
                        factor_unpivoted_stride3::<5, 4, 6>(n, &mut self.data, scale, inv)
                    }
                    (2, 2) => factor_unpivoted_window::<2, 3>(n, &mut self.data, scale, inv),
                    _ => factor_unpivoted_general(n, self.kl, self.ku, &mut self.data, scale)
                        .then_some(0),
                }
            };
            if let Some(done) = done {
                let kv = self.kl + self.ku;
                let ld = self.ld;
                for j in done..self.n {
                    self.inv_diag[j] = 1.0 / self.data[j * ld + kv];
                }
                for (j, p) in self.pivots.iter_mut().enumerate() {
                    *p = j;
                }
                self.u_width = self.ku;
                self.kind = if self.symmetric && self.kl == self.ku {
                    self.counts.ldlt += 1;
                    FactorKind::Ldlt
                } else {
                    self.counts.unpivoted += 1;
                    FactorKind::Unpivoted
                };
                self.factored = true;
                return Ok(());
            }
            refill(self);
            self.counts.pivoted_fallbacks += 1;
        } else {
            self.counts.pivoted += 1;
        }
        self.kind = FactorKind::Pivoted;
        self.factor_pivoted()
    }

    /// Largest |A(i, j)| of each row i, before factorisation.
    fn compute_row_scale(&mut self) {
        match (self.kl, self.ku) {
            (4, 4) => return self.compute_row_scale_band::<4, 4>(),
            (6, 6) => return self.compute_row_scale_band::<6, 6>(),
            (2, 2) => return self.compute_row_scale_band::<2, 2>(),
            _ => {}
        }
        let (n, kl, ku, ld) = (self.n, self.kl, self.ku, self.ld);
        let w = kl + ku + 1;
        self.row_scale.iter_mut().for_each(|v| *v = 0.0);
        // Column j holds rows j − ku ..= j + kl at storage rows kl ..< kl + w.
        for j in 0..n {
            let col = &self.data[j * ld + kl..j * ld + kl + w];
            if j >= ku && j + kl < n {
                let rows = &mut self.row_scale[j - ku..j - ku + w];
                for (s, a) in rows.iter_mut().zip(col) {
                    *s = s.max(a.abs());
                }
            } else {
                for (t, a) in col.iter().enumerate() {
                    let i = j + t;
                    if i >= ku && i - ku < n {
                        let s = &mut self.row_scale[i - ku];
                        *s = s.max(a.abs());
                    }
                }
            }
        }
    }

    /// [`BandMatrix::compute_row_scale`] with the bandwidths known at compile time.
    fn compute_row_scale_band<const KL: usize, const KU: usize>(&mut self) {
        let (n, ld) = (self.n, self.ld);
        let w = KL + KU + 1;
        self.row_scale.iter_mut().for_each(|v| *v = 0.0);
        if n < w + 1 {
            return self.compute_row_scale_general();
        }
        assert!(self.data.len() >= n * ld && self.row_scale.len() >= n);
        for j in 0..n {
            let start = j * ld + KL;
            if j >= KU && j + KL < n {
                for t in 0..KL + KU + 1 {
                    // SAFETY: j − KU + t ≤ j + KL < n and start + t < (j + 1)·ld ≤ n·ld.
                    unsafe {
                        let a = self.data.get_unchecked(start + t).abs();
                        let s = self.row_scale.get_unchecked_mut(j - KU + t);
                        if a > *s {
                            *s = a;
                        }
                    }
                }
            } else {
                for t in 0..KL + KU + 1 {
                    let i = j + t;
                    if i >= KU && i - KU < n {
                        let a = self.data[start + t].abs();
                        let s = &mut self.row_scale[i - KU];
                        if a > *s {
                            *s = a;
                        }
                    }
                }
            }
        }
    }

    fn compute_row_scale_general(&mut self) {
        let (n, kl, ku, ld) = (self.n, self.kl, self.ku, self.ld);
        for j in 0..n {
            for t in 0..=kl + ku {
                let i = j + t;
                if i >= ku && i - ku < n {
                    let a = self.data[j * ld + kl + t].abs();
                    let s = &mut self.row_scale[i - ku];
                    *s = s.max(a);
                }
            }
        }
    }

    /// In-place LU factorisation with partial (row) pivoting, as LAPACK `gbtf2`.
    fn factor_pivoted(&mut self) -> Result<(), BandedError> {
        // The factors overwrite the matrix: its row scales no longer describe it.
        self.row_scales_set = false;
        // Fill-in rows must start at zero.
        let ld = self.ld;
        for j in 0..self.n {
            self.data[j * ld..j * ld + self.kl].fill(0.0);
        }
        // Compile-time bandwidths let the compiler unroll the inner loops for the
        // solver's (4, 4) band; other shapes take the general path.
        let r = match (self.kl, self.ku) {
            (4, 4) => factor_band::<4, 4>(self.n, &mut self.data, &mut self.pivots),
            (6, 6) => factor_band::<6, 6>(self.n, &mut self.data, &mut self.pivots),
            (2, 2) => factor_band::<2, 2>(self.n, &mut self.data, &mut self.pivots),
            _ => factor_general(self.n, self.kl, self.ku, &mut self.data, &mut self.pivots)
                .map(|_| self.kl + self.ku),
        };
        self.u_width = *r.as_ref().unwrap_or(&(self.kl + self.ku));
        let r = r.map(|_| ());
        if r.is_ok() {
            let kv = self.kl + self.ku;
            for j in 0..self.n {
                self.inv_diag[j] = 1.0 / self.data[j * ld + kv];
            }
        }
        self.factored = r.is_ok();
        r
    }

    /// Solve A·x = b in place (b becomes x). Requires `factor` first.
    pub fn solve_in_place(&self, b: &mut [f64]) {
        debug_assert!(self.factored, "solve before factor");
        if self.kind == FactorKind::Ldlt {
            return match self.kl {
                2 => solve_ldlt_k::<2>(self.n, &self.data, &self.inv_diag, b),
                _ => solve_ldlt(self.n, self.kl, self.ld, &self.data, &self.inv_diag, b),
            };
        }
        if self.kind == FactorKind::Unpivoted {
            match (self.kl, self.ku) {
                (4, 4) => return solve_unpivoted::<4, 4>(self.n, &self.data, &self.inv_diag, b),
                (6, 6) => return solve_unpivoted::<6, 6>(self.n, &self.data, &self.inv_diag, b),
                (2, 2) => return solve_unpivoted::<2, 2>(self.n, &self.data, &self.inv_diag, b),
                _ => {}
            }
        }
        match (self.kl, self.ku) {
            (4, 4) if self.u_width <= 4 => {
                solve_band::<4, 4, 4>(self.n, &self.data, &self.pivots, &self.inv_diag, b)
            }
            (4, 4) => solve_band::<4, 4, 8>(self.n, &self.data, &self.pivots, &self.inv_diag, b),
            (6, 6) if self.u_width <= 6 => {
                solve_band::<6, 6, 6>(self.n, &self.data, &self.pivots, &self.inv_diag, b)
            }
            (6, 6) => solve_band::<6, 6, 12>(self.n, &self.data, &self.pivots, &self.inv_diag, b),
            (2, 2) if self.u_width <= 2 => {
                solve_band::<2, 2, 2>(self.n, &self.data, &self.pivots, &self.inv_diag, b)
            }
            (2, 2) => solve_band::<2, 2, 4>(self.n, &self.data, &self.pivots, &self.inv_diag, b),
            _ => solve_general(self.n, self.kl, self.ku, &self.data, &self.pivots, b),
        }
    }
}

/// True when the pivot `p` of row `j` is usable without row interchanges.
#[inline]
fn pivot_ok(p: f64, row_scale: f64) -> bool {
    p.is_finite() && p.abs() > PIVOT_TOLERANCE * row_scale && p != 0.0
}

/// The LU without interchanges for a (6, 6) band with the [`Envelope::Stride3`] envelope
/// `[F0, F1, F2]`: column j's four multipliers (rows j + 1, j + 2, j + 3, j + F) are
/// applied to the four entries of U in row j (columns j + 1, j + 2, j + 3, j + F), F =
/// F_{j mod 3}, all offsets known at compile time. The entries skipped are zero in the
/// plain right-looking elimination too, so the factors are its factors to the last bit
/// (unit test). Stores 1/U(j, j) of the columns it factors and returns how many (the
/// tail is general).
fn factor_unpivoted_stride3<const F0: usize, const F1: usize, const F2: usize>(
    n: usize,
    data: &mut [f64],
    row_scale: &[f64],
    inv_diag: &mut [f64],
) -> Option<usize> {
    const K: usize = 6;
    const LD: usize = 3 * K + 1;
    const KV: usize = 2 * K;
    assert!([F0, F1, F2].iter().all(|f| (4..=K).contains(f)));
    if n <= 2 * K + 1 {
        return factor_unpivoted_general(n, K, K, data, row_scale).then_some(0);
    }
    let body = n - K; // columns whose rows and columns j + K fit
    assert!(data.len() >= n * LD && row_scale.len() >= n && inv_diag.len() >= n);
    /// One column: false when its pivot fails.
    #[inline(always)]
    fn column<const F: usize>(
        j: usize,
        data: &mut [f64],
        row_scale: &[f64],
        inv_diag: &mut [f64],
    ) -> bool {
        let col = j * LD + KV;
        let piv = data[col];
        if !pivot_ok(piv, row_scale[j]) {
            return false;
        }
        let inv = 1.0 / piv;
        inv_diag[j] = inv;
        // SAFETY (here and below): j + K < n, so every A(j + r, j + c) with r, c ≤ K lies
        // below n·LD (asserted by the caller).
        unsafe {
            let l = [
                *data.get_unchecked(col + 1) * inv,
                *data.get_unchecked(col + 2) * inv,
                *data.get_unchecked(col + 3) * inv,
                *data.get_unchecked(col + F) * inv,
            ];
            *data.get_unchecked_mut(col + 1) = l[0];
            *data.get_unchecked_mut(col + 2) = l[1];
            *data.get_unchecked_mut(col + 3) = l[2];
            *data.get_unchecked_mut(col + F) = l[3];
            for c in [1, 2, 3, F] {
                let base = (j + c) * LD + KV - c; // A(j, j + c)
                let a = *data.get_unchecked(base);
                *data.get_unchecked_mut(base + 1) -= l[0] * a;
                *data.get_unchecked_mut(base + 2) -= l[1] * a;
                *data.get_unchecked_mut(base + 3) -= l[2] * a;
                *data.get_unchecked_mut(base + F) -= l[3] * a;
            }
        }
        true
    }
    for j in 0..body {
        let ok = match j % 3 {
            0 => column::<F0>(j, data, row_scale, inv_diag),
            1 => column::<F1>(j, data, row_scale, inv_diag),
            _ => column::<F2>(j, data, row_scale, inv_diag),
        };
        if !ok {
            return None;
        }
    }
    factor_unpivoted_tail(body, n, K, K, data, row_scale).then_some(body)
}

/// The LU without interchanges for KL = KU = K (W = K + 1) with the active
/// (K + 1) × (K + 1) block held in local variables: at column j it holds A(j..=j+K, j..=j+K) with every
/// update so far; the pivot row and the multipliers are stored as they are final, the
/// block shifts by one, and the new row and column come from memory, where no update has
/// touched them yet. The operations and their order are those of the plain right-looking
/// elimination (the same factors to the last bit, unit test), but no value is stored and
/// read back within the serial chain (column by column through memory, stores of one
/// width read back at another stalled the store-to-load forwarding).
fn factor_unpivoted_window<const K: usize, const W: usize>(
    n: usize,
    data: &mut [f64],
    row_scale: &[f64],
    inv_diag: &mut [f64],
) -> Option<usize> {
    assert_eq!(W, K + 1);
    let ld = 3 * K + 1;
    let kv = 2 * K;
    if n <= 2 * K + 1 {
        return factor_unpivoted_general(n, K, K, data, row_scale).then_some(0);
    }
    assert!(data.len() >= n * ld && row_scale.len() >= n && inv_diag.len() >= n);
    let at = |i: usize, j: usize| j * ld + kv + i - j;
    let body = n - K;
    let mut win = [[0.0f64; W]; W];
    for (r, row) in win.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = data[at(r, c)];
        }
    }
    for j in 0..body {
        let piv = win[0][0];
        if !pivot_ok(piv, row_scale[j]) {
            return None;
        }
        let inv = 1.0 / piv;
        inv_diag[j] = inv;
        let mut l = [0.0f64; K];
        for r in 0..K {
            l[r] = win[r + 1][0] * inv;
        }
        // SAFETY: j + K < n for j < body, so every (i, c) below has i, c < n and
        // at(i, c) < n·ld (asserted); |i − c| ≤ K keeps it inside the band.
        unsafe {
            for c in 0..W {
                *data.get_unchecked_mut(at(j, j + c)) = win[0][c];
            }
            for r in 0..K {
                *data.get_unchecked_mut(at(j + 1 + r, j)) = l[r];
            }
        }
        let mut next = [[0.0f64; W]; W];
        for r in 0..K {
            for c in 0..K {
                next[r][c] = win[r + 1][c + 1] - l[r] * win[0][c + 1];
            }
        }
        if j + 1 < body {
            // Row j + 1 + K and column j + 1 + K enter the block untouched.
            unsafe {
                for c in 0..W {
                    next[K][c] = *data.get_unchecked(at(j + 1 + K, j + 1 + c));
                }
                for r in 0..K {
                    next[r][K] = *data.get_unchecked(at(j + 1 + r, j + 1 + K));
                }
            }
        } else {
            // The last K rows and columns go back for the tail.
            unsafe {
                for r in 0..K {
                    for c in 0..K {
                        *data.get_unchecked_mut(at(j + 1 + r, j + 1 + c)) = next[r][c];
                    }
                }
            }
        }
        win = next;
    }
    factor_unpivoted_tail(body, n, K, K, data, row_scale).then_some(body)
}

fn factor_unpivoted_general(
    n: usize,
    kl: usize,
    ku: usize,
    data: &mut [f64],
    row_scale: &[f64],
) -> bool {
    factor_unpivoted_tail(0, n, kl, ku, data, row_scale)
}

/// Columns `from..n` of the unpivoted LU with run-time bandwidths.
fn factor_unpivoted_tail(
    from: usize,
    n: usize,
    kl: usize,
    ku: usize,
    data: &mut [f64],
    row_scale: &[f64],
) -> bool {
    let ld = 2 * kl + ku + 1;
    let kv = kl + ku;
    for j in from..n {
        let col = j * ld + kv;
        let piv = data[col];
        if !pivot_ok(piv, row_scale[j]) {
            return false;
        }
        let km = kl.min(n - 1 - j);
        let inv = 1.0 / piv;
        for r in 1..=km {
            data[col + r] *= inv;
        }
        for c in 1..=ku.min(n - 1 - j) {
            let base = (j + c) * ld + kv - c;
            let a = data[base];
            if a != 0.0 {
                for r in 1..=km {
                    data[base + r] -= data[col + r] * a;
                }
            }
        }
    }
    true
}

/// LDLᵀ of a symmetric band matrix (half-bandwidth k) on its lower triangle, in place:
/// column j holds d_j on the diagonal and l_{j+r, j} below. Returns false when a pivot
/// is not positive or is tiny against its row's scale.
fn factor_ldlt(n: usize, k: usize, ld: usize, data: &mut [f64], row_scale: &[f64]) -> bool {
    factor_ldlt_tail(0, n, k, ld, data, row_scale)
}

/// Columns `from..n` of [`factor_ldlt`].
fn factor_ldlt_tail(
    from: usize,
    n: usize,
    k: usize,
    ld: usize,
    data: &mut [f64],
    row_scale: &[f64],
) -> bool {
    let kv = 2 * k; // kl + ku
    for j in from..n {
        let col = j * ld + kv;
        let d = data[col];
        if d.is_nan() || d <= PIVOT_TOLERANCE * row_scale[j] || !d.is_finite() {
            return false;
        }
        let km = k.min(n - 1 - j);
        let inv = 1.0 / d;
        // l_r = A(j + r, j)/d; A(j + r, j + c) −= l_r · A(j + c, j) for r ≥ c.
        for c in 1..=km {
            let a_cj = data[col + c]; // A(j + c, j), not yet scaled
            let base = (j + c) * ld + kv; // diagonal of column j + c
            for r in c..=km {
                data[base + (r - c)] -= data[col + r] * inv * a_cj;
            }
        }
        for r in 1..=km {
            data[col + r] *= inv;
        }
    }
    true
}

/// [`factor_ldlt`] with the half-bandwidth known at compile time (the quiescent system's
/// K = 2, W = K + 1), the active lower (K + 1) × (K + 1) block held in local variables:
/// the same operations in the same order (the same factors to the last bit, unit test).
fn factor_ldlt_k<const K: usize, const W: usize>(
    n: usize,
    data: &mut [f64],
    row_scale: &[f64],
    inv_diag: &mut [f64],
) -> Option<usize> {
    assert_eq!(W, K + 1);
    let ld = 3 * K + 1;
    let kv = 2 * K;
    if n <= 2 * K + 1 {
        return factor_ldlt(n, K, ld, data, row_scale).then_some(0);
    }
    assert!(data.len() >= n * ld && row_scale.len() >= n && inv_diag.len() >= n);
    let at = |i: usize, j: usize| j * ld + kv + i - j; // i ≥ j: the lower band
    let body = n - K;
    // win[r][c] = A(j + r, j + c) for c ≤ r, with every update so far (as in
    // `factor_unpivoted_window`: nothing of the serial chain goes through memory).
    let mut win = [[0.0f64; W]; W];
    for r in 0..W {
        for c in 0..=r {
            win[r][c] = data[at(r, c)];
        }
    }
    for j in 0..body {
        let d = win[0][0];
        if d.is_nan() || d <= PIVOT_TOLERANCE * row_scale[j] || !d.is_finite() {
            return None;
        }
        let inv = 1.0 / d;
        inv_diag[j] = inv;
        let mut a = [0.0f64; K];
        for (c, a) in a.iter_mut().enumerate() {
            *a = win[c + 1][0];
        }
        let l = a.map(|a| a * inv);
        // SAFETY: j + K < n for j < body, so every (i, c) below has c ≤ i < n and
        // at(i, c) < n·ld (asserted), inside the band.
        unsafe {
            *data.get_unchecked_mut(at(j, j)) = d;
            for (r, l) in l.iter().enumerate() {
                *data.get_unchecked_mut(at(j + 1 + r, j)) = *l;
            }
        }
        let mut next = [[0.0f64; W]; W];
        for c in 1..=K {
            for r in c..=K {
                next[r - 1][c - 1] = win[r][c] - l[r - 1] * a[c - 1];
            }
        }
        if j + 1 < body {
            // Row j + 1 + K enters the block untouched.
            unsafe {
                for c in 0..W {
                    next[K][c] = *data.get_unchecked(at(j + 1 + K, j + 1 + c));
                }
            }
        } else {
            unsafe {
                for r in 0..K {
                    for c in 0..=r {
                        *data.get_unchecked_mut(at(j + 1 + r, j + 1 + c)) = next[r][c];
                    }
                }
            }
        }
        win = next;
    }
    factor_ldlt_tail(body, n, K, ld, data, row_scale).then_some(body)
}

/// [`solve_ldlt`] with the half-bandwidth known at compile time, row by row with the
/// newest value carried in a register (as [`solve_unpivoted`]); every product is
/// subtracted in the order [`solve_ldlt`] applies it, so the result is the same to the
/// last bit.
fn solve_ldlt_k<const K: usize>(n: usize, data: &[f64], inv_diag: &[f64], b: &mut [f64]) {
    let ld = 3 * K + 1;
    let kv = 2 * K;
    if n <= K {
        return solve_ldlt(n, K, ld, data, inv_diag, b);
    }
    assert!(data.len() >= n * ld && inv_diag.len() >= n && b.len() >= n);
    // L y = b (L as the unit lower factor of a (K, K) band matrix: the same storage).
    forward_unit_lower::<K, K>(n, data, b);
    for j in 0..n {
        b[j] *= inv_diag[j];
    }
    // Lᵀ x = z: x_j = z_j − Σ_(r = 1..K) L(j + r, j) x_(j+r), in column j.
    let body = n - K;
    for j in (body..n).rev() {
        let col = j * ld + kv;
        let mut s = b[j];
        for r in 1..=K.min(n - 1 - j) {
            s -= data[col + r] * b[j + r];
        }
        b[j] = s;
    }
    let mut next = b[body];
    for j in (0..body).rev() {
        let col = j * ld + kv;
        // SAFETY: j + K < n, so col + K < n·ld and j + r < n.
        unsafe {
            let mut s = *b.get_unchecked(j) - *data.get_unchecked(col + 1) * next;
            for r in 2..=K {
                s -= *data.get_unchecked(col + r) * *b.get_unchecked(j + r);
            }
            *b.get_unchecked_mut(j) = s;
            next = s;
        }
    }
}

/// Solve with the LDLᵀ factors: L y = b, D z = y, Lᵀ x = z.
fn solve_ldlt(n: usize, k: usize, ld: usize, data: &[f64], inv_diag: &[f64], b: &mut [f64]) {
    let kv = 2 * k;
    for j in 0..n {
        let col = j * ld + kv;
        let bj = b[j];
        for r in 1..=k.min(n - 1 - j) {
            b[j + r] -= data[col + r] * bj;
        }
    }
    for j in 0..n {
        b[j] *= inv_diag[j];
    }
    for j in (0..n).rev() {
        let col = j * ld + kv;
        let mut s = b[j];
        for r in 1..=k.min(n - 1 - j) {
            s -= data[col + r] * b[j + r];
        }
        b[j] = s;
    }
}

/// One column of `gbtf2`: pivot search, row interchange, scaling, rank-1 update.
/// `ju` tracks the last column touched by interchanges so far.
fn eliminate_column(
    j: usize,
    n: usize,
    kl: usize,
    ku: usize,
    data: &mut [f64],
    pivots: &mut [usize],
    ju: &mut usize,
) -> Result<(), BandedError> {
    let ld = 2 * kl + ku + 1;
    let kv = kl + ku;
    let km = kl.min(n - 1 - j);
    let col = j * ld + kv; // diagonal of column j
    let mut jp = 0usize;
    let mut best = data[col].abs();
    for r in 1..=km {
        let v = data[col + r].abs();
        if v > best {
            best = v;
            jp = r;
        }
    }
    pivots[j] = j + jp;
    if best == 0.0 || !best.is_finite() {
        return Err(BandedError::Singular { column: j });
    }
    *ju = (*ju).max((j + ku + jp).min(n - 1));
    if jp != 0 {
        for c in j..=*ju {
            let a = c * ld + kv + j - c;
            data.swap(a, a + jp);
        }
    }
    if km > 0 {
        let inv = 1.0 / data[col];
        for r in 1..=km {
            data[col + r] *= inv;
        }
        for c in (j + 1)..=*ju {
            let base = c * ld + kv + j - c;
            let a = data[base];
            if a != 0.0 {
                for r in 1..=km {
                    data[base + r] -= data[col + r] * a;
                }
            }
        }
    }
    Ok(())
}

fn factor_general(
    n: usize,
    kl: usize,
    ku: usize,
    data: &mut [f64],
    pivots: &mut [usize],
) -> Result<(), BandedError> {
    let mut ju = 0usize;
    for j in 0..n {
        eliminate_column(j, n, kl, ku, data, pivots, &mut ju)?;
    }
    Ok(())
}

/// `factor_general` with the bandwidths known at compile time; the last KL columns
/// (shorter sub-diagonal) go through the general code. The body repeats the column step
/// of `eliminate_column` with fixed-length loops on purpose: calling `eliminate_column`
/// here instead was measured at 0.71 against 0.60 ms per continuation point (web 5).
/// Returns the upper bandwidth U actually reached (KU when no row was interchanged).
fn factor_band<const KL: usize, const KU: usize>(
    n: usize,
    data: &mut [f64],
    pivots: &mut [usize],
) -> Result<usize, BandedError> {
    let ld = 2 * KL + KU + 1;
    let kv = KL + KU;
    if n <= KL + 1 {
        return factor_general(n, KL, KU, data, pivots).map(|_| kv);
    }
    let mut ju = 0usize;
    let mut width = KU;
    let body = n - KL; // columns with a full sub-diagonal
    for j in 0..body {
        let col = j * ld + kv;
        let mut jp = 0usize;
        let mut best = data[col].abs();
        for r in 1..=KL {
            let v = data[col + r].abs();
            if v > best {
                best = v;
                jp = r;
            }
        }
        pivots[j] = j + jp;
        if best == 0.0 || !best.is_finite() {
            return Err(BandedError::Singular { column: j });
        }
        ju = ju.max((j + KU + jp).min(n - 1));
        width = width.max(ju - j);
        if jp != 0 {
            for c in j..=ju {
                let a = c * ld + kv + j - c;
                data.swap(a, a + jp);
            }
        }
        let inv = 1.0 / data[col];
        let mut l = [0.0f64; KL];
        for r in 0..KL {
            data[col + 1 + r] *= inv;
            l[r] = data[col + 1 + r];
        }
        debug_assert!(ju < n && data.len() >= n * ld);
        for c in (j + 1)..=ju {
            let base = c * ld + kv + j - c;
            // SAFETY: c <= ju < n and kv + j − c + KL < ld, so base + KL < n·ld.
            unsafe {
                let a = *data.get_unchecked(base);
                if a != 0.0 {
                    for r in 0..KL {
                        *data.get_unchecked_mut(base + 1 + r) -= l[r] * a;
                    }
                }
            }
        }
    }
    // Tail: the last KL columns have a shorter sub-diagonal.
    for j in body..n {
        eliminate_column(j, n, KL, KU, data, pivots, &mut ju)?;
        width = width.max(ju - j);
    }
    Ok(width)
}

fn solve_general(n: usize, kl: usize, ku: usize, data: &[f64], pivots: &[usize], b: &mut [f64]) {
    let ld = 2 * kl + ku + 1;
    let kv = kl + ku;
    for j in 0..n {
        let p = pivots[j];
        if p != j {
            b.swap(j, p);
        }
        let km = kl.min(n - 1 - j);
        let bj = b[j];
        if bj != 0.0 {
            let col = j * ld + kv;
            for r in 1..=km {
                b[j + r] -= data[col + r] * bj;
            }
        }
    }
    for j in (0..n).rev() {
        let col = j * ld + kv;
        b[j] /= data[col];
        let bj = b[j];
        if bj != 0.0 {
            let lo = j.saturating_sub(kv);
            for i in lo..j {
                b[i] -= data[col + i - j] * bj;
            }
        }
    }
}

/// `UW` is the upper bandwidth of U to sweep in the back substitution (≤ KL + KU).
fn solve_band<const KL: usize, const KU: usize, const UW: usize>(
    n: usize,
    data: &[f64],
    pivots: &[usize],
    inv_diag: &[f64],
    b: &mut [f64],
) {
    let ld = 2 * KL + KU + 1;
    let kv = KL + KU;
    if n <= kv + KL + 1 {
        return solve_general(n, KL, KU, data, pivots, b);
    }
    let body = n - KL;
    assert!(data.len() >= n * ld && pivots.len() >= n && inv_diag.len() >= n && b.len() >= n);
    for j in 0..body {
        let p = pivots[j];
        if p != j {
            b.swap(j, p);
        }
        let col = j * ld + kv;
        // SAFETY: j + KL < n and col + KL < n·ld, checked by the assert above.
        unsafe {
            let bj = *b.get_unchecked(j);
            for r in 0..KL {
                *b.get_unchecked_mut(j + 1 + r) -= *data.get_unchecked(col + 1 + r) * bj;
            }
        }
    }
    for j in body..n {
        let p = pivots[j];
        if p != j {
            b.swap(j, p);
        }
        let km = KL.min(n - 1 - j);
        let bj = b[j];
        let col = j * ld + kv;
        for r in 1..=km {
            b[j + r] -= data[col + r] * bj;
        }
    }
    // Back substitution: column j of U holds rows j − UW ..= j (the entries above are
    // zero when no interchange widened U).
    for j in (kv..n).rev() {
        let col = j * ld + kv;
        // SAFETY: UW <= kv <= j < n, so j − UW + r < n and col − UW + r < n·ld.
        unsafe {
            let bj = *b.get_unchecked(j) * *inv_diag.get_unchecked(j);
            *b.get_unchecked_mut(j) = bj;
            for r in 0..UW {
                *b.get_unchecked_mut(j - UW + r) -= *data.get_unchecked(col - UW + r) * bj;
            }
        }
    }
    for j in (0..kv).rev() {
        let col = j * ld + kv;
        b[j] *= inv_diag[j];
        let bj = b[j];
        for i in 0..j {
            b[i] -= data[col + i - j] * bj;
        }
    }
}

/// L y = b in place for the unit lower factor of a (KL, KU) band matrix (L(i, i − r) in
/// column i − r at offset KL + KU + r), row by row with y_(i−1) carried in a register and
/// the products subtracted farthest first, as the column-oriented loop applies them.
/// Shared by the unpivoted LU and the LDLᵀ solves (for LDLᵀ, KL = KU = K).
fn forward_unit_lower<const KL: usize, const KU: usize>(n: usize, data: &[f64], b: &mut [f64]) {
    let ld = 2 * KL + KU + 1;
    let kv = KL + KU;
    assert!(data.len() >= n * ld && b.len() >= n);
    let head = KL.min(n);
    for i in 0..head {
        let mut s = b[i];
        for r in (1..=i).rev() {
            s -= data[(i - r) * ld + kv + r] * b[i - r];
        }
        b[i] = s;
    }
    if n > KL {
        // y_(i−1) is carried in a register: only the last product waits for it.
        let mut last = b[KL - 1];
        for i in KL..n {
            // SAFETY: KL ≤ i < n, so (i − r)·ld + kv + r < n·ld for 1 ≤ r ≤ KL, and i < n
            // (asserted lengths).
            unsafe {
                let mut s = *b.get_unchecked(i);
                for r in (2..=KL).rev() {
                    s -= *data.get_unchecked((i - r) * ld + kv + r) * *b.get_unchecked(i - r);
                }
                s -= *data.get_unchecked((i - 1) * ld + kv + 1) * last;
                *b.get_unchecked_mut(i) = s;
                last = s;
            }
        }
    }
}

/// Solve with the factors of [`factor_unpivoted_window`] (no interchanges, U of width KU), row
/// by row: y_i = b_i − Σ L(i, i−r) y_(i−r), then x_i = (y_i − Σ U(i, i+r) x_(i+r))/u_ii,
/// the newest value carried in a register. The products are subtracted in the
/// order the column-oriented [`solve_band`] applies them (farthest first), so the result
/// is the same to the last bit, but the serial chain from one row to the next is one
/// multiply-subtract (and the scaling by 1/u_ii) instead of a store and a reload.
fn solve_unpivoted<const KL: usize, const KU: usize>(
    n: usize,
    data: &[f64],
    inv_diag: &[f64],
    b: &mut [f64],
) {
    let ld = 2 * KL + KU + 1;
    let kv = KL + KU;
    assert!(data.len() >= n * ld && inv_diag.len() >= n && b.len() >= n);
    // U(i, i + r) is in column i + r at offset kv − r.
    forward_unit_lower::<KL, KU>(n, data, b);
    let tail = n.saturating_sub(KU);
    for i in (tail..n).rev() {
        let mut s = b[i];
        for r in (1..n - i).rev() {
            s -= data[(i + r) * ld + kv - r] * b[i + r];
        }
        b[i] = s * inv_diag[i];
    }
    if n > KU {
        // x_(i+1) is carried in a register.
        let mut next = b[tail];
        for i in (0..tail).rev() {
            // SAFETY: i + KU < n, so (i + r)·ld + kv − r < n·ld for 1 ≤ r ≤ KU.
            unsafe {
                let mut s = *b.get_unchecked(i);
                for r in (2..=KU).rev() {
                    s -= *data.get_unchecked((i + r) * ld + kv - r) * *b.get_unchecked(i + r);
                }
                s -= *data.get_unchecked((i + 1) * ld + kv - 1) * next;
                let x = s * *inv_diag.get_unchecked(i);
                *b.get_unchecked_mut(i) = x;
                next = x;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic pseudo-random numbers (no extra dependency).
    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
    }

    /// A (k, k) band matrix with `diag` on the diagonal and entries in ±0.5 elsewhere.
    fn dominant(n: usize, k: usize, diag: f64, seed: &mut u64) -> BandMatrix {
        let mut a = BandMatrix::zeros(n, k, k);
        for i in 0..n {
            for j in i.saturating_sub(k)..=(i + k).min(n - 1) {
                a.add(i, j, if i == j { diag } else { lcg(seed) });
            }
        }
        a
    }

    fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(u, v)| (u - v).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn solves_random_banded_system_needing_pivots() {
        for (n, kl, ku) in [
            (60, 4, 4),
            (61, 2, 2),
            (40, 3, 1),
            (5, 4, 4),
            (75, 6, 6),
            (9, 6, 6),
        ] {
            check_random(n, kl, ku);
        }
    }

    fn check_random(n: usize, kl: usize, ku: usize) {
        let mut a = BandMatrix::zeros(n, kl, ku);
        let mut s = 7u64;
        for i in 0..n {
            for j in i.saturating_sub(kl)..=(i + ku).min(n - 1) {
                // Small diagonal forces row interchanges.
                let v = if i == j {
                    1e-3 * lcg(&mut s)
                } else {
                    lcg(&mut s)
                };
                a.add(i, j, v);
            }
        }
        let x_true: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut b = vec![0.0; n];
        a.mul_vec(&x_true, &mut b);
        let mut lu = a.clone();
        lu.factor().unwrap();
        lu.solve_in_place(&mut b);
        let err = max_abs_diff(&b, &x_true);
        assert!(err < 1e-9, "max error {err}");
    }

    #[test]
    fn diagonally_dominant_system_keeps_the_narrow_u_band() {
        let (n, ku) = (50, 4);
        let a = dominant(n, ku, 20.0, &mut 3u64);
        let x_true: Vec<f64> = (0..n).map(|i| 1.0 + i as f64).collect();
        let mut b = vec![0.0; n];
        a.mul_vec(&x_true, &mut b);
        let mut lu = a.clone();
        lu.factor().unwrap();
        assert_eq!(lu.u_width, ku, "no interchange expected");
        lu.solve_in_place(&mut b);
        let err = max_abs_diff(&b, &x_true);
        assert!(err < 1e-12, "max error {err}");
    }

    #[test]
    fn row_oriented_unpivoted_solve_is_the_column_solve_to_the_last_bit() {
        // Diagonally dominant: factored without interchanges. Every size from below the
        // band width up, both compiled band shapes; the residual checked at every size.
        for (kl, n_max) in [(4usize, 30usize), (2, 14), (6, 40)] {
            for n in 1..=n_max {
                let mut s = 5u64 + n as u64;
                let a = dominant(n, kl, 9.0, &mut s);
                let b0: Vec<f64> = (0..n).map(|_| lcg(&mut s)).collect();
                let mut f = a.clone();
                f.factor().unwrap();
                assert_eq!(f.kind, FactorKind::Unpivoted);
                let (mut rows, mut cols) = (b0.clone(), b0.clone());
                f.solve_in_place(&mut rows);
                match kl {
                    4 => solve_band::<4, 4, 4>(n, &f.data, &f.pivots, &f.inv_diag, &mut cols),
                    6 => solve_band::<6, 6, 6>(n, &f.data, &f.pivots, &f.inv_diag, &mut cols),
                    _ => solve_band::<2, 2, 2>(n, &f.data, &f.pivots, &f.inv_diag, &mut cols),
                }
                // (solve_band hands matrices up to 3·kl + 1 rows to the general loop,
                // which subtracts in another order.)
                if n > 3 * kl + 1 {
                    assert_eq!(rows, cols, "kl = {kl}, n = {n}");
                }
                // And it solves the system.
                let mut back = vec![0.0; n];
                a.mul_vec(&rows, &mut back);
                let err = max_abs_diff(&back, &b0);
                assert!(err < 1e-13, "kl = {kl}, n = {n}: residual {err}");
            }
        }
    }

    /// The LU without interchanges of `a` by the plain right-looking elimination on a
    /// dense copy (multipliers by the reciprocal pivot, every entry updated column after
    /// column), written back in band storage: the oracle of the structured kernels, which
    /// must give these factors to the last bit (they skip only updates by exact zeros).
    fn dense_lu(a: &BandMatrix) -> Vec<f64> {
        let n = a.n;
        let mut d: Vec<Vec<f64>> = (0..n)
            .map(|i| (0..n).map(|j| a.get(i, j)).collect())
            .collect();
        for k in 0..n {
            let inv = 1.0 / d[k][k];
            for i in k + 1..n {
                d[i][k] *= inv;
            }
            for j in k + 1..n {
                let u = d[k][j];
                for i in k + 1..n {
                    d[i][j] -= d[i][k] * u;
                }
            }
        }
        let mut data = a.data.clone();
        for i in 0..n {
            for j in 0..n {
                if a.in_band(i, j) {
                    data[a.idx(i, j)] = d[i][j];
                } else {
                    assert_eq!(d[i][j], 0.0, "fill outside the band at ({i}, {j})");
                }
            }
        }
        data
    }

    /// `a` factored by `factor` (the structured kernel its shape and envelope select)
    /// against [`dense_lu`]: the same factors and reciprocal pivots, bit for bit.
    fn check_against_dense(mut a: BandMatrix, label: &str) {
        let want = dense_lu(&a);
        a.factor().expect("factors");
        assert_eq!(a.factor_kind(), FactorKind::Unpivoted, "{label}");
        assert_eq!(a.data, want, "{label}");
        for j in 0..a.n {
            assert_eq!(a.inv_diag[j], 1.0 / want[a.idx(j, j)], "{label}, j = {j}");
        }
    }

    #[test]
    fn structured_unpivoted_factors_are_the_dense_elimination_to_the_last_bit() {
        // The windowed kernels (4, 4) and (2, 2), the general loop (3, 1) and an
        // undeclared (6, 6) band, every size through the small-matrix path, the body and
        // the tail.
        for (k, n_max) in [(4usize, 30usize), (2, 14), (6, 40)] {
            for n in 1..=n_max {
                let a = dominant(n, k, 9.0, &mut (17u64 + n as u64));
                check_against_dense(a, &format!("({k}, {k}), n = {n}"));
            }
        }
        for n in 1..=20 {
            let mut a = BandMatrix::zeros(n, 3, 1);
            let mut s = 5u64 + n as u64;
            for i in 0..n {
                for j in i.saturating_sub(3)..=(i + 1).min(n - 1) {
                    a.add(i, j, if i == j { 6.0 } else { lcg(&mut s) });
                }
            }
            check_against_dense(a, &format!("(3, 1), n = {n}"));
        }
        // The stride-3 kernel: random (6, 6) bands holding only entries of the [5, 4, 6]
        // envelope (the grooved system's), every size.
        let far = [5usize, 4, 6];
        for n in 1..=60 {
            let mut s = 71u64 + n as u64;
            let mut a = BandMatrix::zeros(n, 6, 6);
            for i in 0..n {
                for j in i.saturating_sub(6)..=(i + 6).min(n - 1) {
                    let d = i.abs_diff(j);
                    if d <= 3 || d == far[i.min(j) % 3] {
                        a.add(i, j, if i == j { 12.0 } else { lcg(&mut s) });
                    }
                }
            }
            a.declare_envelope(Envelope::Stride3 { far });
            assert!(a.within_envelope());
            // An entry outside the envelope is seen.
            if n > 8 {
                let mut b = a.clone();
                b.add(7, 2, 1.0);
                assert!(!b.within_envelope(), "n = {n}");
            }
            check_against_dense(a, &format!("stride 3, n = {n}"));
        }
    }

    #[test]
    fn ldlt_solves_symmetric_positive_definite_systems_of_every_size() {
        // A = BᵀB + I with B banded: symmetric positive definite of half-bandwidth k. The
        // unrolled K = 2 path (the quiescent system), its tail and the general loop for
        // k = 3 all reproduce x to roundoff, and report an LDLᵀ factorisation; the
        // unrolled solve gives the general loop's result to the last bit.
        for (n, k) in [
            (2, 2),
            (3, 2),
            (4, 2),
            (5, 2),
            (6, 2),
            (7, 2),
            (8, 2),
            (57, 2),
            (40, 3),
        ] {
            let mut a = BandMatrix::zeros_symmetric(n, k);
            let mut s = 11u64;
            let bands: Vec<Vec<f64>> = (0..n)
                .map(|_| (0..=k).map(|_| lcg(&mut s)).collect())
                .collect();
            // B(i, i + d) = bands[i][d]; (BᵀB)(i, j) = Σ_m B(m, i) B(m, j).
            for i in 0..n {
                for j in i.saturating_sub(k)..=(i + k).min(n - 1) {
                    let mut v = if i == j { 1.0 } else { 0.0 };
                    for m in i.max(j).saturating_sub(k)..=i.min(j) {
                        v += bands[m][i - m] * bands[m][j - m];
                    }
                    a.add(i, j, v);
                }
            }
            let x_true: Vec<f64> = (0..n).map(|i| (i as f64 * 0.61).cos()).collect();
            let mut b = vec![0.0; n];
            a.mul_vec(&x_true, &mut b);
            let mut f = a.clone();
            f.factor().unwrap();
            assert_eq!(f.kind, FactorKind::Ldlt, "n = {n}, k = {k}");
            if k == 2 {
                let mut loop_form = a.clone();
                loop_form.row_scale = (0..n).map(|j| a.get(j, j).abs()).collect();
                assert!(factor_ldlt(
                    n,
                    k,
                    3 * k + 1,
                    &mut loop_form.data,
                    &loop_form.row_scale
                ));
                assert_eq!(
                    loop_form.data, f.data,
                    "n = {n}: the unrolled factors are the loop's"
                );
            }
            let mut general = b.clone();
            solve_ldlt(n, k, 3 * k + 1, &f.data, &f.inv_diag, &mut general);
            f.solve_in_place(&mut b);
            assert_eq!(
                b, general,
                "n = {n}, k = {k}: the unrolled solve is the loop's"
            );
            let err = max_abs_diff(&b, &x_true);
            assert!(err < 1e-12, "n = {n}, k = {k}: max error {err}");
        }
    }

    #[test]
    fn singular_matrix_is_reported() {
        let mut a = BandMatrix::zeros(3, 1, 1);
        a.add(0, 0, 1.0);
        a.add(1, 1, 1.0);
        // row/column 2 all zero
        assert_eq!(a.factor(), Err(BandedError::Singular { column: 2 }));
    }
}
