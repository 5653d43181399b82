//! Marching squares: contour segments of a function sampled on a rectilinear grid, with
//! missing samples (a failed solve) leaving their cells empty. Saddle cells are
//! resolved by the cell-centre average.

/// Segments of the level set `z = level` of `z[i][j]` sampled at `(xs[i], ys[j])`.
pub fn contour(xs: &[f64], ys: &[f64], z: &[Vec<Option<f64>>], level: f64) -> Vec<[(f64, f64); 2]> {
    let mut out = Vec::new();
    for i in 0..xs.len().saturating_sub(1) {
        for j in 0..ys.len().saturating_sub(1) {
            let corner = |a: usize, b: usize| z.get(a).and_then(|r| r.get(b)).copied().flatten();
            // Corners counter-clockwise from (x_i, y_j).
            let (Some(v0), Some(v1), Some(v2), Some(v3)) = (
                corner(i, j),
                corner(i + 1, j),
                corner(i + 1, j + 1),
                corner(i, j + 1),
            ) else {
                continue;
            };
            let p = [
                (xs[i], ys[j]),
                (xs[i + 1], ys[j]),
                (xs[i + 1], ys[j + 1]),
                (xs[i], ys[j + 1]),
            ];
            let v = [v0, v1, v2, v3];
            let case = (0..4).fold(0, |c, k| c | (usize::from(v[k] > level) << k));
            // Crossing on edge k (from corner k to corner k+1).
            let edge = |k: usize| {
                let (a, b) = (k, (k + 1) % 4);
                let t = (level - v[a]) / (v[b] - v[a]);
                (
                    p[a].0 + t * (p[b].0 - p[a].0),
                    p[a].1 + t * (p[b].1 - p[a].1),
                )
            };
            let mut seg = |a: usize, b: usize| out.push([edge(a), edge(b)]);
            match case {
                0 | 15 => {}
                1 | 14 => seg(3, 0),
                2 | 13 => seg(0, 1),
                3 | 12 => seg(3, 1),
                4 | 11 => seg(1, 2),
                6 | 9 => seg(0, 2),
                7 | 8 => seg(2, 3),
                5 | 10 => {
                    let centre_above = (v0 + v1 + v2 + v3) / 4.0 > level;
                    // Case 5: corners 0 and 2 above. Joined through the centre when it is above.
                    if (case == 5) == centre_above {
                        seg(3, 2);
                        seg(0, 1);
                    } else {
                        seg(3, 0);
                        seg(1, 2);
                    }
                }
                _ => unreachable!("four corners give 16 cases"),
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circle_of_a_paraboloid_lies_on_its_radius() {
        // z = x² + y² on [-1, 1]²: the level 0.23 is the circle of radius sqrt(0.23), which
        // passes through no grid node (92 is not a sum of two squares).
        let xs: Vec<f64> = (0..41).map(|i| -1.0 + i as f64 * 0.05).collect();
        let z: Vec<Vec<Option<f64>>> = xs
            .iter()
            .map(|x| xs.iter().map(|y| Some(x * x + y * y)).collect())
            .collect();
        let segs = contour(&xs, &xs, &z, 0.23);
        assert!(segs.len() > 30);
        for s in &segs {
            for (x, y) in s {
                let r = (x * x + y * y).sqrt();
                // Linear interpolation of a quadratic on a 0.05 grid: error below h²/4.
                assert!((r - 0.23f64.sqrt()).abs() < 0.0007, "r = {r}");
            }
        }
        // Closed: every end point is shared by two segments.
        let key = |p: &(f64, f64)| ((p.0 * 1e9).round() as i64, (p.1 * 1e9).round() as i64);
        let mut ends = std::collections::BTreeMap::new();
        for s in &segs {
            for p in s {
                *ends.entry(key(p)).or_insert(0) += 1;
            }
        }
        assert!(ends.values().all(|&n| n == 2));
    }

    #[test]
    fn missing_samples_leave_their_cells_empty() {
        let xs = [0.0, 1.0, 2.0];
        let z = vec![
            vec![Some(0.0), Some(0.0), Some(0.0)],
            vec![Some(1.0), None, Some(1.0)],
            vec![Some(2.0), Some(2.0), Some(2.0)],
        ];
        // Every cell touches the missing centre sample.
        assert!(contour(&xs, &xs, &z, 0.5).is_empty());
        let full: Vec<Vec<Option<f64>>> = (0..3).map(|i| vec![Some(i as f64); 3]).collect();
        let s = contour(&xs, &xs, &full, 0.5);
        assert_eq!(s.len(), 2);
        for seg in s {
            assert!(seg.iter().all(|p| (p.0 - 0.5).abs() < 1e-12));
        }
    }
}
