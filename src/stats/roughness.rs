//! Areal roughness parameters (ISO 25178-2) of a height map.
//!
//! 1. **Levelling**: the least-squares mean plane z = a + b x + c y over the valid points
//!    is subtracted; invalid points (NaN) are excluded and counted.
//! 2. **Height parameters** on the levelled surface: Sa = mean |z|, Sq = rms z,
//!    Ssk = mean z³/Sq³, Sku = mean z⁴/Sq⁴, Sp = max z, Sv = −min z, Sz = Sp + Sv.
//! 3. **Feature parameters** (ISO 25178-2 §6, watershed segmentation with Wolf pruning):
//!    - hills are the basins of steepest ascent (each pixel climbs to its highest
//!      8-neighbour until a local maximum); pits the same on −z;
//!    - Wolf pruning at `wolf_fraction` · Sz (default 5 %): a peak whose height above
//!      its key saddle (the saddle through which it first meets a higher peak when the
//!      surface is flooded from the top) is below the threshold is merged into the
//!      motif across that saddle — this is exactly the pruning of the change tree,
//!      computed by one descending flood with union–find;
//!    - by default motifs touching the map border are excluded (their peak may lie
//!      outside the measured area); invalid points are holes that neither split nor
//!      exclude a motif;
//!    - S5p = mean height of the five highest remaining peaks, S5v = mean depth of the
//!      five deepest remaining pits, S10z = S5p + S5v. With fewer than five features the
//!      mean is over those found and the count is reported.
//!
//! The paper's R_pm is S5p and its R_z is S10z (both "measured from the mean plane").
//! Cost: one sort (O(N log N)) and near-linear union–find per map. Memory: the map is
//! levelled in place ([`roughness_owned`]); pits are segmented on the same array with
//! the sign flipped; the segmentation holds five u32 arrays per point (order, basin,
//! union–find parent, key saddle, motif across the saddle) and one byte of border flag,
//! so the whole reduction needs about 28 bytes per point with the heights (28.5 measured
//! on a 4096 x 4096 map, 68.5 before: `cargo bench --bench roughness`).

/// Options of the feature parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeatureOptions {
    /// Wolf pruning threshold as a fraction of Sz.
    pub wolf_fraction: f64,
    /// Exclude motifs touching the border.
    pub exclude_border: bool,
}

impl Default for FeatureOptions {
    fn default() -> Self {
        Self {
            wolf_fraction: 0.05,
            exclude_border: true,
        }
    }
}

/// Roughness of one map (heights in m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Roughness {
    pub valid_points: usize,
    pub invalid_points: usize,
    pub sa: f64,
    pub sq: f64,
    pub ssk: f64,
    pub sku: f64,
    pub sp: f64,
    pub sv: f64,
    pub sz: f64,
    /// None when no significant peak (pit) survived.
    pub s5p: Option<f64>,
    pub s5v: Option<f64>,
    pub s10z: Option<f64>,
    /// Significant, non-excluded peaks and pits found (S5p uses up to five).
    pub peaks_found: usize,
    pub pits_found: usize,
}

/// Least-squares mean plane removed; NaN stays NaN. Coordinates are centred for
/// conditioning. Returns None when fewer than three valid points.
pub fn level(nx: usize, ny: usize, dx: f64, dy: f64, z: &[f64]) -> Option<Vec<f64>> {
    let mut out = z.to_vec();
    level_in_place(nx, ny, dx, dy, &mut out).then_some(out)
}

/// [`level`] on the map itself; false (map untouched) when fewer than three valid points.
pub fn level_in_place(nx: usize, ny: usize, dx: f64, dy: f64, z: &mut [f64]) -> bool {
    let (mut n, mut sx, mut sy, mut sz) = (0.0, 0.0, 0.0, 0.0);
    for iy in 0..ny {
        for ix in 0..nx {
            let v = z[iy * nx + ix];
            if v.is_finite() {
                n += 1.0;
                sx += ix as f64 * dx;
                sy += iy as f64 * dy;
                sz += v;
            }
        }
    }
    if n < 3.0 {
        return false;
    }
    let (mx, my, mz) = (sx / n, sy / n, sz / n);
    let (mut xx, mut xy, mut yy, mut xz, mut yz) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for iy in 0..ny {
        for ix in 0..nx {
            let v = z[iy * nx + ix];
            if v.is_finite() {
                let (x, y, w) = (ix as f64 * dx - mx, iy as f64 * dy - my, v - mz);
                xx += x * x;
                xy += x * y;
                yy += y * y;
                xz += x * w;
                yz += y * w;
            }
        }
    }
    let det = xx * yy - xy * xy;
    let (b, c) = if det.abs() > 1e-300 {
        ((xz * yy - yz * xy) / det, (yz * xx - xz * xy) / det)
    } else if xx > 0.0 {
        (xz / xx, 0.0)
    } else if yy > 0.0 {
        (0.0, yz / yy)
    } else {
        (0.0, 0.0)
    };
    for iy in 0..ny {
        for ix in 0..nx {
            let k = iy * nx + ix;
            if z[k].is_finite() {
                z[k] -= mz + b * (ix as f64 * dx - mx) + c * (iy as f64 * dy - my);
            }
        }
    }
    true
}

/// All parameters of a levelled or raw map (levels a copy first).
pub fn roughness(
    nx: usize,
    ny: usize,
    dx: f64,
    dy: f64,
    z: &[f64],
    opts: &FeatureOptions,
) -> Option<Roughness> {
    roughness_owned(nx, ny, dx, dy, z.to_vec(), opts)
}

/// [`roughness`] of a map that is no longer needed: levelled in place, no copy.
pub fn roughness_owned(
    nx: usize,
    ny: usize,
    dx: f64,
    dy: f64,
    mut lz: Vec<f64>,
    opts: &FeatureOptions,
) -> Option<Roughness> {
    if !level_in_place(nx, ny, dx, dy, &mut lz) {
        return None;
    }
    let valid = || lz.iter().copied().filter(|v| v.is_finite());
    let count = valid().count();
    let n = count as f64;
    let sa = valid().map(|v| v.abs()).sum::<f64>() / n;
    let m2 = valid().map(|v| v * v).sum::<f64>() / n;
    let sq = m2.sqrt();
    let (ssk, sku) = if sq > 0.0 {
        (
            valid().map(|v| v.powi(3)).sum::<f64>() / n / sq.powi(3),
            valid().map(|v| v.powi(4)).sum::<f64>() / n / (m2 * m2),
        )
    } else {
        (0.0, 0.0)
    };
    let sp = valid().fold(f64::NEG_INFINITY, f64::max);
    let sv = -valid().fold(f64::INFINITY, f64::min);
    let sz = sp + sv;
    let threshold = opts.wolf_fraction * sz;
    let peaks = significant_features(nx, ny, &lz, 1.0, threshold, opts.exclude_border);
    let pits = significant_features(nx, ny, &lz, -1.0, threshold, opts.exclude_border);
    let top5 = |v: &[f64]| -> Option<f64> {
        let k = v.len().min(5);
        (k > 0).then(|| v[..k].iter().sum::<f64>() / k as f64)
    };
    let (s5p, s5v) = (top5(&peaks), top5(&pits));
    Some(Roughness {
        valid_points: count,
        invalid_points: lz.len() - count,
        sa,
        sq,
        ssk,
        sku,
        sp,
        sv,
        sz,
        s5p,
        s5v,
        s10z: s5p.zip(s5v).map(|(a, b)| a + b),
        peaks_found: peaks.len(),
        pits_found: pits.len(),
    })
}

fn find(parent: &mut [u32], mut a: u32) -> u32 {
    while parent[a as usize] != a {
        let p = parent[a as usize];
        parent[a as usize] = parent[p as usize];
        a = parent[a as usize];
    }
    a
}

/// Heights of the significant peaks (Wolf pruning at `threshold`), highest first,
/// excluding peaks whose merged motif touches the border when `exclude_border`.
pub fn significant_peaks(
    nx: usize,
    ny: usize,
    z: &[f64],
    threshold: f64,
    exclude_border: bool,
) -> Vec<f64> {
    significant_features(nx, ny, z, 1.0, threshold, exclude_border)
}

/// The significant peaks of `sign` · z (sign −1: the pits, as depths), highest first.
///
/// Arrays per point: the order of descent, the basin (written over the steepest-ascent
/// pointer), the union–find parent (whose roots are always their region's highest
/// point, so no separate region peak is kept), and for local maxima their key saddle and
/// the basin across it; the owner of each motif reuses the parent array.
fn significant_features(
    nx: usize,
    ny: usize,
    z: &[f64],
    sign: f64,
    threshold: f64,
    exclude_border: bool,
) -> Vec<f64> {
    let n = nx * ny;
    const NONE: u32 = u32::MAX;
    let h = |i: usize| sign * z[i];
    // Total order: higher first, ties broken by index (plateaus stay consistent).
    let higher = |a: usize, b: usize| h(a) > h(b) || (h(a) == h(b) && a < b);
    // Sort (key, index) pairs whose key orders like `total_cmp` reversed: the sort then
    // reads no heights (no random access), and the ties fall to the index as above.
    let descending = |x: f64| {
        let b = x.to_bits();
        !(if b >> 63 == 1 { !b } else { b | (1 << 63) })
    };
    let mut keyed: Vec<(u64, u32)> = (0..n as u32)
        .filter(|&i| z[i as usize].is_finite())
        .map(|i| (descending(h(i as usize)), i))
        .collect();
    keyed.sort_unstable();
    let order: Vec<u32> = keyed.iter().map(|&(_, i)| i).collect();
    drop(keyed);
    let neighbours = |i: usize, out: &mut [usize; 8]| -> usize {
        let (ix, iy) = ((i % nx) as isize, (i / nx) as isize);
        let mut k = 0;
        for dy in -1..=1isize {
            for dx in -1..=1isize {
                if dx == 0 && dy == 0 {
                    continue;
                }
                let (x, y) = (ix + dx, iy + dy);
                if x >= 0 && y >= 0 && (x as usize) < nx && (y as usize) < ny {
                    let j = y as usize * nx + x as usize;
                    if z[j].is_finite() {
                        out[k] = j;
                        k += 1;
                    }
                }
            }
        }
        k
    };
    // 1. Basins of steepest (highest-neighbour) ascent: basin[i] = its local maximum.
    //    First the pointer up, then (from the top, where the pixel above is resolved)
    //    the basin over it.
    let mut basin = vec![NONE; n];
    let mut nb = [0usize; 8];
    for &i in &order {
        let i = i as usize;
        let k = neighbours(i, &mut nb);
        let mut best = i;
        for &j in &nb[..k] {
            if higher(j, best) {
                best = j;
            }
        }
        basin[i] = best as u32;
    }
    for &i in &order {
        let i = i as usize;
        let u = basin[i] as usize;
        if u != i {
            basin[i] = basin[u];
        }
    }
    // 2. Descending flood with union–find. A region's root is its highest point: a new
    //    region starts at its peak, and a merge hangs the lower regions under the root
    //    of the highest one.
    let mut parent: Vec<u32> = vec![NONE; n];
    // For every local maximum merged into a higher region: its key saddle and the
    // basin across it.
    let mut saddle = vec![NONE; n];
    let mut owner_basin = vec![NONE; n];
    for &i in &order {
        let i = i as usize;
        let k = neighbours(i, &mut nb);
        let mut roots: [u32; 8] = [NONE; 8];
        let mut across: [u32; 8] = [NONE; 8];
        let mut nr = 0;
        for &j in &nb[..k] {
            if parent[j] == NONE {
                continue;
            }
            let r = find(&mut parent, j as u32);
            if !roots[..nr].contains(&r) {
                roots[nr] = r;
                across[nr] = basin[j];
                nr += 1;
            }
        }
        if nr == 0 {
            parent[i] = i as u32;
            continue;
        }
        // The region with the highest peak survives.
        let mut best = 0;
        for m in 1..nr {
            if higher(roots[m] as usize, roots[best] as usize) {
                best = m;
            }
        }
        let survivor = roots[best];
        for m in 0..nr {
            if m == best {
                continue;
            }
            let pk = roots[m] as usize;
            saddle[pk] = i as u32;
            // The motif across the key saddle: the survivor's basin next to this pixel.
            owner_basin[pk] = across[best];
            parent[pk] = survivor;
        }
        parent[i] = survivor;
    }
    let prominence = |p: usize| match saddle[p] {
        NONE => f64::INFINITY,
        s => h(p) - h(s as usize),
    };
    // 3. Resolve every local maximum to the significant peak owning its motif.
    let significant = |p: usize| prominence(p) >= threshold;
    let mut owner = parent;
    owner.fill(NONE);
    // Insignificant peaks point across their key saddle; saddle heights rise along the
    // chain, so it ends at a significant peak.
    let maxima: Vec<u32> = order
        .iter()
        .copied()
        .filter(|&i| basin[i as usize] == i)
        .collect();
    drop(order);
    // Resolve in order of decreasing key-saddle height (= decreasing z − prominence).
    let mut by_saddle: Vec<(f64, u32)> = maxima
        .iter()
        .map(|&m| (h(m as usize) - prominence(m as usize).min(1e300), m))
        .collect();
    by_saddle.sort_by(|a, b| b.0.total_cmp(&a.0));
    let maxima: Vec<u32> = by_saddle.into_iter().map(|(_, m)| m).collect();
    for &m in &maxima {
        if significant(m as usize) {
            owner[m as usize] = m;
        }
    }
    let mut chain = Vec::new();
    for &m in &maxima {
        chain.clear();
        let mut c = m as usize;
        while owner[c] == NONE {
            chain.push(c);
            c = owner_basin[c] as usize;
        }
        let o = owner[c];
        for &x in &chain {
            owner[x] = o;
        }
    }
    // 4. Border test on merged motifs.
    let mut touches = vec![false; if exclude_border { n } else { 0 }];
    if exclude_border {
        for i in 0..n {
            if !z[i].is_finite() {
                continue;
            }
            let (ix, iy) = (i % nx, i / nx);
            if ix == 0 || iy == 0 || ix == nx - 1 || iy == ny - 1 {
                touches[owner[basin[i] as usize] as usize] = true;
            }
        }
    }
    let mut peaks: Vec<f64> = maxima
        .iter()
        .map(|&m| m as usize)
        .filter(|&m| significant(m) && !(exclude_border && touches[m]))
        .map(h)
        .collect();
    peaks.sort_by(|a, b| b.total_cmp(a));
    peaks
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bump(nx: usize, ny: usize, z: &mut [f64], cx: f64, cy: f64, h: f64, r: f64) {
        for iy in 0..ny {
            for ix in 0..nx {
                let d2 = (ix as f64 - cx).powi(2) + (iy as f64 - cy).powi(2);
                z[iy * nx + ix] += h * (-d2 / (r * r)).exp();
            }
        }
    }

    fn noise(n: usize, amp: f64, seed: u64) -> Vec<f64> {
        let mut r = crate::rng::Rng::new(seed);
        (0..n).map(|_| (r.uniform() - 0.5) * amp).collect()
    }

    /// A lattice of bumps (rows 0, 2, 4, …) and pits (rows 1, 3, …) on a rough
    /// background far below the 5 % pruning threshold. Interior features carry known
    /// heights; the rest are unit features that tile the map, so the interior motifs
    /// are closed and the border motifs excluded.
    fn lattice(bumps: &[f64], pits: &[f64]) -> (usize, usize, Vec<f64>, Vec<usize>) {
        let (nx, ny, pitch) = (240, 240, 24.0);
        let mut z = noise(nx * ny, 0.01, 7);
        let (mut kb, mut kp) = (0, 0);
        let mut centres = vec![0usize; bumps.len() + pits.len()];
        for j in 0..10 {
            for i in 0..10 {
                let (cx, cy) = (12.0 + pitch * i as f64, 12.0 + pitch * j as f64);
                let interior = (2..8).contains(&i) && (2..8).contains(&j);
                let centre = cy as usize * nx + cx as usize;
                let h = if j % 2 == 0 {
                    if interior && kb < bumps.len() {
                        centres[kb] = centre;
                        kb += 1;
                        bumps[kb - 1]
                    } else {
                        1.0
                    }
                } else if interior && kp < pits.len() {
                    centres[bumps.len() + kp] = centre;
                    kp += 1;
                    pits[kp - 1]
                } else {
                    -1.0
                };
                bump(nx, ny, &mut z, cx, cy, h, 3.0);
            }
        }
        assert_eq!((kb, kp), (bumps.len(), pits.len()));
        (nx, ny, z, centres)
    }

    #[test]
    fn lattice_with_known_bumps_and_pits() {
        let bumps = [5.0, 4.0, 3.5, 3.0, 2.5, 2.0, 1.8];
        let pits = [-6.0, -4.5, -4.0, -3.0, -2.6, -1.5];
        let (nx, ny, z, centres) = lattice(&bumps, &pits);
        let lz = level(nx, ny, 1.0, 1.0, &z).unwrap();
        let r = roughness(nx, ny, 1.0, 1.0, &z, &FeatureOptions::default()).unwrap();
        // Exact values on the levelled map at the known apexes (the bump centres, where
        // the curvature beats the noise), independent of the segmentation.
        let s5p: f64 = (0..5).map(|k| lz[centres[k]]).sum::<f64>() / 5.0;
        let s5v: f64 = -(0..5).map(|k| lz[centres[bumps.len() + k]]).sum::<f64>() / 5.0;
        assert!((r.s5p.unwrap() - s5p).abs() < 1e-12, "{:?} vs {s5p}", r.s5p);
        assert!((r.s5v.unwrap() - s5v).abs() < 1e-12, "{:?} vs {s5v}", r.s5v);
        assert!((s5p - 3.6).abs() < 0.05 && (s5v - 4.02).abs() < 0.05);
        // At least the clearly enclosed features (3 rows × 6 columns) survive, and the
        // border rows of the 50-bump and 50-pit lattices do not.
        assert!(r.peaks_found >= 18 && r.peaks_found < 50, "{r:?}");
        assert!(r.pits_found >= 18 && r.pits_found < 50, "{r:?}");
    }

    #[test]
    fn border_motifs_and_small_bumps_are_excluded() {
        let (nx, ny, mut z, _) = lattice(&[3.0], &[]);
        let before = roughness(nx, ny, 1.0, 1.0, &z, &FeatureOptions::default()).unwrap();
        // A huge bump on the border is not a peak of this map; a tiny one is pruned.
        bump(nx, ny, &mut z, 0.0, 100.0, 9.0, 3.0);
        bump(nx, ny, &mut z, 100.0, 106.0, 0.2, 1.0);
        let r = roughness(nx, ny, 1.0, 1.0, &z, &FeatureOptions::default()).unwrap();
        assert!((r.s5p.unwrap() - before.s5p.unwrap()).abs() < 0.01, "{r:?}");
        let all = FeatureOptions {
            exclude_border: false,
            ..Default::default()
        };
        let with_border = roughness(nx, ny, 1.0, 1.0, &z, &all).unwrap();
        assert!(with_border.peaks_found > r.peaks_found);
        assert!(with_border.s5p.unwrap() > r.s5p.unwrap() + 1.0);
    }

    #[test]
    fn sinusoid_sa_sq_closed_form() {
        // z = A cos(2π (x − x_c)/λ) over whole periods, symmetric about the centre so the
        // mean plane is z = 0: Sa = 2A/π, Sq = A/√2, Ssk = 0, Sku = 1.5.
        let (nx, ny, a) = (4000, 5, 1.5e-6);
        let z: Vec<f64> = (0..nx * ny)
            .map(|k| a * (2.0 * std::f64::consts::PI * ((k % nx) as f64 - 1999.5) / 400.0).cos())
            .collect();
        let r = roughness(nx, ny, 1e-6, 1e-6, &z, &FeatureOptions::default()).unwrap();
        assert!(
            (r.sa / (2.0 * a / std::f64::consts::PI) - 1.0).abs() < 1e-3,
            "{}",
            r.sa
        );
        assert!((r.sq / (a / 2f64.sqrt()) - 1.0).abs() < 1e-3, "{}", r.sq);
        assert!(r.ssk.abs() < 1e-2 && (r.sku - 1.5).abs() < 1e-2);
    }

    #[test]
    fn gaussian_random_surface_has_zero_skew_and_kurtosis_three() {
        // Sum of 12 uniforms per point (Irwin–Hall), smoothed: Gaussian to good accuracy.
        let (nx, ny) = (300, 300);
        let u: Vec<Vec<f64>> = (0..12).map(|k| noise(nx * ny, 1.0, 100 + k)).collect();
        let z: Vec<f64> = (0..nx * ny)
            .map(|i| u.iter().map(|v| v[i]).sum::<f64>() * 1e-6)
            .collect();
        let r = roughness(nx, ny, 1e-6, 1e-6, &z, &FeatureOptions::default()).unwrap();
        assert!(r.ssk.abs() < 0.03, "Ssk {}", r.ssk);
        assert!((r.sku - 3.0).abs() < 0.1, "Sku {}", r.sku);
        assert!((r.sq / 1e-6 - 1.0).abs() < 0.02);
    }

    #[test]
    fn tilt_and_offset_do_not_change_parameters() {
        let (nx, ny) = (120, 90);
        let mut s = 12345u64;
        let z: Vec<f64> = (0..nx * ny)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 1e-6
            })
            .collect();
        let tilted: Vec<f64> = (0..nx * ny)
            .map(|k| z[k] + 3e-3 + 2e-2 * (k % nx) as f64 * 1e-6 - 1e-2 * (k / nx) as f64 * 1e-6)
            .collect();
        let a = roughness(nx, ny, 1e-6, 1e-6, &z, &FeatureOptions::default()).unwrap();
        let b = roughness(nx, ny, 1e-6, 1e-6, &tilted, &FeatureOptions::default()).unwrap();
        for (u, v) in [
            (a.sa, b.sa),
            (a.sq, b.sq),
            (a.sz, b.sz),
            (a.s10z.unwrap(), b.s10z.unwrap()),
        ] {
            assert!((u - v).abs() < 1e-6 * u.abs() + 1e-15, "{u} vs {v}");
        }
    }
}
