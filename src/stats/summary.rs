//! Summary statistics with Student-t confidence intervals.

/// Two-sided 97.5 % quantile of Student's t with `dof` degrees of freedom.
pub fn t975(dof: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match dof {
        0 => f64::NAN,
        d if d <= 30 => T[d - 1],
        d => {
            // Cornish–Fisher expansion about the normal quantile.
            let z: f64 = super::Z95;
            let n = d as f64;
            z + (z.powi(3) + z) / (4.0 * n)
                + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * n * n)
        }
    }
}

/// Mean, sample standard deviation, half-width of the 95 % interval, n.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    pub mean: f64,
    pub std: Option<f64>,
    pub ci95: Option<f64>,
    pub n: usize,
}

/// Half-width of the 95 % Student interval of the mean of `n` ≥ 2 values with standard
/// deviation `std`.
pub fn mean_ci95(std: f64, n: usize) -> f64 {
    t975(n - 1) * std / (n as f64).sqrt()
}

pub fn summarize(v: &[f64]) -> Option<Summary> {
    let n = v.len();
    if n == 0 {
        return None;
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return Some(Summary {
            mean,
            std: None,
            ci95: None,
            n,
        });
    }
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let std = var.sqrt();
    Some(Summary {
        mean,
        std: Some(std),
        ci95: Some(mean_ci95(std, n)),
        n,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_table3_interval_for_four_locations() {
        // Table 3, web 1 Rpm: std 0.62 over 4 locations -> ±0.99.
        assert!((t975(3) * 0.62 / 2.0 - 0.99).abs() < 0.005);
        assert!((t975(1000) - 1.962).abs() < 1e-3);
        let s = summarize(&[1.0, 2.0, 3.0]).unwrap();
        assert_eq!(s.mean, 2.0);
        assert_eq!(s.std, Some(1.0));
    }
}
