//! Hypothesis tests of the diagnosis: the Wald–Wolfowitz runs test on residual signs, the
//! χ² test of standardised residuals, Pearson correlation with its t test, the one-sided
//! paired t test, the one-sided Wilcoxon signed-rank test, and Holm's step-down correction for a family of p-values.
//! Distribution functions come from `statrs`.

use statrs::distribution::{ChiSquared, ContinuousCDF, Normal, StudentsT};

/// A test's statistic and p-value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TestResult {
    pub statistic: f64,
    pub p_value: f64,
}

/// Runs of one sign in a sequence (zeros dropped): (runs, n₊, n₋).
pub fn count_runs(values: &[f64]) -> (usize, usize, usize) {
    let signs: Vec<bool> = values
        .iter()
        .filter(|v| **v != 0.0)
        .map(|v| *v > 0.0)
        .collect();
    let runs = if signs.is_empty() {
        0
    } else {
        1 + signs.windows(2).filter(|w| w[0] != w[1]).count()
    };
    let np = signs.iter().filter(|s| **s).count();
    (runs, np, signs.len() - np)
}

/// Mean and variance of the number of runs under randomness (Wald & Wolfowitz 1940).
pub fn runs_moments(np: usize, nm: usize) -> (f64, f64) {
    let (a, b) = (np as f64, nm as f64);
    let n = a + b;
    if n < 2.0 {
        return (n, 0.0);
    }
    let mean = 1.0 + 2.0 * a * b / n;
    let var = 2.0 * a * b * (2.0 * a * b - n) / (n * n * (n - 1.0));
    (mean, var)
}

/// Runs test over several sequences (each ordered, e.g. one web's residuals by speed):
/// the runs and their moments are summed, z = (R − E + ½)/√Var with a continuity
/// correction, one-sided for too few runs (clustered signs). None without variance.
pub fn runs_test(sequences: &[Vec<f64>]) -> Option<TestResult> {
    let (mut r, mut e, mut v) = (0.0, 0.0, 0.0);
    for s in sequences {
        let (runs, np, nm) = count_runs(s);
        let (m, var) = runs_moments(np, nm);
        r += runs as f64;
        e += m;
        v += var;
    }
    if v <= 0.0 {
        return None;
    }
    let z = (r - e + 0.5) / v.sqrt();
    let p = Normal::standard().cdf(z);
    Some(TestResult {
        statistic: z,
        p_value: p.min(1.0),
    })
}

/// χ² = Σ zᵢ² of standardised residuals against χ²(dof): upper-tail p.
pub fn chi_square_test(z: &[f64], dof: f64) -> Option<TestResult> {
    if dof < 1.0 {
        return None;
    }
    let c: f64 = z.iter().map(|v| v * v).sum();
    let d = ChiSquared::new(dof).ok()?;
    Some(TestResult {
        statistic: c,
        p_value: d.sf(c),
    })
}

/// Pearson correlation of x and y with its two-sided t-test p (n − 2 dof); None when
/// either is constant or n < 3.
pub fn correlation(x: &[f64], y: &[f64]) -> Option<TestResult> {
    let n = x.len();
    if n < 3 || y.len() != n {
        return None;
    }
    let (mx, my) = (
        x.iter().sum::<f64>() / n as f64,
        y.iter().sum::<f64>() / n as f64,
    );
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx).powi(2);
        syy += (b - my).powi(2);
    }
    let scale = 1e-12 * (mx.abs().max(1.0)).powi(2) * n as f64;
    if sxx <= scale || syy <= 0.0 {
        return None;
    }
    let r = (sxy / (sxx * syy).sqrt()).clamp(-1.0, 1.0);
    Some(TestResult {
        statistic: r,
        p_value: correlation_p(r, n),
    })
}

/// Two-sided p of a Pearson correlation r over n points: t = r √((n−2)/(1−r²)).
pub fn correlation_p(r: f64, n: usize) -> f64 {
    if n < 3 {
        return 1.0;
    }
    let dof = (n - 2) as f64;
    if r.abs() >= 1.0 {
        return 0.0;
    }
    let t = r * (dof / (1.0 - r * r)).sqrt();
    let d = StudentsT::new(0.0, 1.0, dof).expect("dof > 0");
    (2.0 * d.sf(t.abs())).min(1.0)
}

/// One-sided paired t test of mean(d) > 0; None with fewer than two differences.
/// With zero spread, p is 0 for a positive mean and 1 otherwise.
pub fn paired_t_greater(d: &[f64]) -> Option<TestResult> {
    let n = d.len();
    if n < 2 {
        return None;
    }
    let m = d.iter().sum::<f64>() / n as f64;
    let s2 = d.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1) as f64;
    if s2 <= 0.0 {
        return Some(TestResult {
            statistic: if m > 0.0 { f64::INFINITY } else { 0.0 },
            p_value: if m > 0.0 { 0.0 } else { 1.0 },
        });
    }
    let t = m / (s2 / n as f64).sqrt();
    let dist = StudentsT::new(0.0, 1.0, (n - 1) as f64).expect("dof > 0");
    Some(TestResult {
        statistic: t,
        p_value: dist.sf(t),
    })
}

/// Largest n for which the Wilcoxon signed-rank p is computed exactly (2ⁿ sign patterns).
pub const WILCOXON_EXACT_MAX: usize = 16;

/// One-sided Wilcoxon signed-rank test of a positive location of d (H1: d tends to be
/// positive). Zeros are dropped; tied |d| get mid-ranks. The p-value is exact for up to
/// `WILCOXON_EXACT_MAX` differences (enumerating every sign pattern), else the normal
/// approximation with the tie-corrected variance and a continuity correction.
pub fn wilcoxon_greater(d: &[f64]) -> Option<TestResult> {
    let v: Vec<f64> = d
        .iter()
        .copied()
        .filter(|x| *x != 0.0 && x.is_finite())
        .collect();
    let n = v.len();
    if n < 2 {
        return None;
    }
    let mut idx: Vec<usize> = (0..n).collect();
    idx.sort_by(|&a, &b| v[a].abs().total_cmp(&v[b].abs()));
    let mut ranks = vec![0.0; n];
    let mut k = 0;
    let mut tie_term = 0.0;
    while k < n {
        let mut e = k;
        while e + 1 < n && v[idx[e + 1]].abs() == v[idx[k]].abs() {
            e += 1;
        }
        let r = (k + e + 2) as f64 / 2.0;
        for &i in &idx[k..=e] {
            ranks[i] = r;
        }
        let t = (e - k + 1) as f64;
        tie_term += t * t * t - t;
        k = e + 1;
    }
    let w: f64 = (0..n).filter(|&i| v[i] > 0.0).map(|i| ranks[i]).sum();
    let p = if n <= WILCOXON_EXACT_MAX {
        let mut at_least = 0u64;
        for mask in 0u64..(1u64 << n) {
            let s: f64 = (0..n)
                .filter(|&i| mask >> i & 1 == 1)
                .map(|i| ranks[i])
                .sum();
            if s >= w - 1e-9 {
                at_least += 1;
            }
        }
        at_least as f64 / (1u64 << n) as f64
    } else {
        let nf = n as f64;
        let mean = nf * (nf + 1.0) / 4.0;
        let var = nf * (nf + 1.0) * (2.0 * nf + 1.0) / 24.0 - tie_term / 48.0;
        let z = (w - mean - 0.5) / var.sqrt();
        Normal::standard().sf(z)
    };
    Some(TestResult {
        statistic: w,
        p_value: p,
    })
}

/// Holm's step-down adjusted p-values (same order as given; None stays None and does not
/// count towards the family size).
pub fn holm(p: &[Option<f64>]) -> Vec<Option<f64>> {
    let mut idx: Vec<usize> = (0..p.len()).filter(|&k| p[k].is_some()).collect();
    idx.sort_by(|&a, &b| p[a].unwrap_or(1.0).total_cmp(&p[b].unwrap_or(1.0)));
    let m = idx.len();
    let mut out = vec![None; p.len()];
    let mut running: f64 = 0.0;
    for (rank, &k) in idx.iter().enumerate() {
        let adj = ((m - rank) as f64 * p[k].unwrap_or(1.0)).min(1.0);
        running = running.max(adj);
        out[k] = Some(running);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_moments_match_a_direct_enumeration() {
        // All arrangements of 3 plus and 3 minus signs: mean and variance of the runs.
        let (mut sum, mut sum2, mut count) = (0.0, 0.0, 0.0);
        for mask in 0u32..64 {
            if mask.count_ones() != 3 {
                continue;
            }
            let v: Vec<f64> = (0..6)
                .map(|k| if mask >> k & 1 == 1 { 1.0 } else { -1.0 })
                .collect();
            let r = count_runs(&v).0 as f64;
            sum += r;
            sum2 += r * r;
            count += 1.0;
        }
        let (mean, var) = runs_moments(3, 3);
        assert!((mean - sum / count).abs() < 1e-12);
        assert!((var - (sum2 / count - (sum / count).powi(2))).abs() < 1e-12);
    }

    #[test]
    fn clustered_signs_are_flagged_and_alternating_ones_are_not() {
        let clustered = vec![vec![1.0, 2.0, 1.0, 0.5, 1.0, -1.0, -2.0, -1.0, -0.5, -1.0]];
        assert!(runs_test(&clustered).unwrap().p_value < 0.01);
        let alternating = vec![(0..10)
            .map(|k| if k % 2 == 0 { 1.0 } else { -1.0 })
            .collect()];
        assert!(runs_test(&alternating).unwrap().p_value > 0.9);
    }

    #[test]
    fn distribution_tails_match_tables() {
        // χ²(10) at 18.307 → 0.05; t(10) two-sided at 2.228 → 0.05 (r from t).
        let z = vec![18.307f64.sqrt()];
        assert!((chi_square_test(&z, 10.0).unwrap().p_value - 0.05).abs() < 1e-4);
        let t: f64 = 2.228;
        let n = 12;
        let r = t / (t * t + (n - 2) as f64).sqrt();
        assert!((correlation_p(r, n) - 0.05).abs() < 1e-4);
        // Paired one-sided: mean 1, sd 1, n = 11 → t = √11, p = P(t10 > 3.317) ≈ 0.0039.
        let d: Vec<f64> = (0..11).map(|k| 1.0 + (k as f64 - 5.0) / 3.3166).collect();
        let r = paired_t_greater(&d).unwrap();
        assert!((r.p_value - 0.0039).abs() < 3e-4, "{r:?}");
    }

    #[test]
    fn wilcoxon_exact_and_normal_tails() {
        // n = 5, all positive: W = 15 is the single most extreme of 32 patterns.
        let r = wilcoxon_greater(&[1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
        assert!((r.p_value - 1.0 / 32.0).abs() < 1e-12);
        // n = 10, ranks 1 and 2 negative: W = 52; W ≥ 52 iff the negative ranks sum to
        // at most 3: {}, {1}, {2}, {3}, {1, 2}, so p = 5/1024.
        let d: Vec<f64> = (1..=10)
            .map(|k| if k <= 2 { -(k as f64) } else { k as f64 })
            .collect();
        let r = wilcoxon_greater(&d).unwrap();
        assert_eq!(r.statistic, 52.0);
        assert!((r.p_value - 5.0 / 1024.0).abs() < 1e-12);
        // n = 30 under the normal approximation: symmetric data give p near 0.5.
        let sym: Vec<f64> = (1..=30)
            .map(|k| if k % 2 == 0 { k as f64 } else { -(k as f64) })
            .collect();
        let p = wilcoxon_greater(&sym).unwrap().p_value;
        assert!((p - 0.5).abs() < 0.1, "{p}");
        // Exact and normal agree closely at n = 16.
        let d16: Vec<f64> = (1..=16)
            .map(|k| if k % 3 == 0 { -(k as f64) } else { k as f64 })
            .collect();
        let exact = wilcoxon_greater(&d16).unwrap();
        let nf = 16.0;
        let z = (exact.statistic - nf * (nf + 1.0) / 4.0 - 0.5)
            / (nf * (nf + 1.0) * (2.0 * nf + 1.0) / 24.0f64).sqrt();
        let approx = Normal::standard().sf(z);
        assert!(
            (exact.p_value - approx).abs() < 0.01,
            "{} vs {approx}",
            exact.p_value
        );
    }

    #[test]
    fn holm_is_step_down_and_monotone() {
        let p = [Some(0.01), None, Some(0.04), Some(0.03)];
        let a = holm(&p);
        assert_eq!(a[1], None);
        assert!((a[0].unwrap() - 0.03).abs() < 1e-12);
        assert!((a[3].unwrap() - 0.06).abs() < 1e-12);
        assert!((a[2].unwrap() - 0.06).abs() < 1e-12);
    }

    #[test]
    fn correlation_of_a_line_and_of_a_constant() {
        let x: Vec<f64> = (0..10).map(|k| k as f64).collect();
        let y: Vec<f64> = x.iter().map(|v| 3.0 - 2.0 * v).collect();
        assert!((correlation(&x, &y).unwrap().statistic + 1.0).abs() < 1e-12);
        assert!(correlation(&[1.0; 10], &y).is_none());
    }
}
