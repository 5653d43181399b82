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
//! Cost: linear in the points — two raster passes and a path-compressed walk for the
//! basins, one raster pass for the events of the flood (the pixels where basins meet),
//! a sort of those events only (about a tenth of the points) and union–find over the
//! peaks. On the rayon pool: the levelling and height sums in fixed chunks added in
//! order ([`SUM_CHUNK_POINTS`]), the basins and the events in bands of rows (a map of
//! [`BANDED_POINTS`] or more; the results are the same for any bands and any number of
//! threads), the sort of the events; the union–find in flood order runs on one thread,
//! with its memory fetched ahead of it. `cargo bench --bench roughness` measures the
//! cost per point from 1024² to 16384² points: it rises by 1.25–1.37 × (the union–find's
//! random reads, and the steepest-ascent paths, leave the caches), n^1.04–1.06.
//! Memory: the map is levelled in place ([`roughness_owned`]); pits are segmented on
//! the same array with the sign flipped; the segmentation holds one u32 label per
//! point, the events written over the labels already read (at most
//! [`EVENT_BYTES_PER_PIXEL`] more per point beside them) and [`PEAK_BYTES`] per peak, so
//! the whole reduction needs about 13 bytes per point with the heights and never more
//! than 18 and a few rows per band (a peak has no peak among its eight neighbours: at
//! most a quarter of the points are peaks). `cargo bench --bench roughness` measures it: 12.7 bytes per point
//! at 16384 × 16384.

use std::ops::Range;

use rayon::prelude::*;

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

/// Points per chunk of the parallel sums (levelling, height parameters; whole rows in
/// the levelling): each chunk is summed in order and the chunks' sums are added in
/// order, so the results do not depend on the threads; a map of at most this many
/// points is summed exactly as one pass in order would.
pub const SUM_CHUNK_POINTS: usize = 1 << 18;

/// Element-wise sum of two partial sums.
fn add<const N: usize>(a: [f64; N], b: [f64; N]) -> [f64; N] {
    std::array::from_fn(|k| a[k] + b[k])
}

/// Rows per chunk of the levelling's sums.
fn sum_chunk_rows(nx: usize) -> usize {
    (SUM_CHUNK_POINTS / nx.max(1)).max(1)
}

/// The sums `term(s, x, y, z)` over the valid points of a map of rows `nx` long, at
/// x = ix dx, y = iy dy: each chunk of `rows` rows in order, the chunks' sums added in
/// order (the levelling's passes).
fn plane_sums<const N: usize>(
    z: &[f64],
    nx: usize,
    rows: usize,
    dx: f64,
    dy: f64,
    term: impl Fn(&mut [f64; N], f64, f64, f64) + Sync,
) -> [f64; N] {
    z.par_chunks(rows * nx)
        .enumerate()
        .map(|(c, part)| {
            let mut s = [0.0; N];
            for (r, row) in part.chunks(nx).enumerate() {
                let y = (c * rows + r) as f64 * dy;
                for (ix, &v) in row.iter().enumerate() {
                    if v.is_finite() {
                        term(&mut s, ix as f64 * dx, y, v);
                    }
                }
            }
            s
        })
        .collect::<Vec<_>>()
        .into_iter()
        .fold([0.0; N], add)
}

/// [`level`] on the map itself; false (map untouched) when fewer than three valid points.
pub fn level_in_place(nx: usize, ny: usize, dx: f64, dy: f64, z: &mut [f64]) -> bool {
    if nx == 0 || ny == 0 {
        return false;
    }
    let z = &mut z[..nx * ny];
    let rows = sum_chunk_rows(nx);
    let [n, sx, sy, sz] = plane_sums(z, nx, rows, dx, dy, |s: &mut [f64; 4], x, y, v| {
        s[0] += 1.0;
        s[1] += x;
        s[2] += y;
        s[3] += v;
    });
    if n < 3.0 {
        return false;
    }
    let (mx, my, mz) = (sx / n, sy / n, sz / n);
    let [xx, xy, yy, xz, yz] = plane_sums(z, nx, rows, dx, dy, |s: &mut [f64; 5], x, y, v| {
        let (x, y, w) = (x - mx, y - my, v - mz);
        s[0] += x * x;
        s[1] += x * y;
        s[2] += y * y;
        s[3] += x * w;
        s[4] += y * w;
    });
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
    z.par_chunks_mut(rows * nx)
        .enumerate()
        .for_each(|(ch, part)| {
            for (r, row) in part.chunks_mut(nx).enumerate() {
                let iy = ch * rows + r;
                for (ix, v) in row.iter_mut().enumerate() {
                    if v.is_finite() {
                        *v -= mz + b * (ix as f64 * dx - mx) + c * (iy as f64 * dy - my);
                    }
                }
            }
        });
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
    Some(roughness_levelled(nx, ny, &lz, opts))
}

/// The height parameters of a levelled map (valid points only).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeightParameters {
    pub valid_points: usize,
    pub sa: f64,
    pub sq: f64,
    pub ssk: f64,
    pub sku: f64,
    pub sp: f64,
    pub sv: f64,
    pub sz: f64,
}

/// Sa, Sq, Ssk, Sku, Sp, Sv and Sz of a levelled map, in one pass: each sum runs over
/// the valid points of a chunk of [`SUM_CHUNK_POINTS`] in order, and the chunks' sums
/// are added in order (a map of one chunk: as a sum of its own would).
pub fn height_parameters(lz: &[f64]) -> HeightParameters {
    let parts: Vec<(usize, [f64; 4], f64, f64)> = lz
        .par_chunks(SUM_CHUNK_POINTS)
        .map(|part| {
            let (mut count, mut s) = (0usize, [-0.0; 4]);
            let (mut max, mut min) = (f64::NEG_INFINITY, f64::INFINITY);
            for &v in part.iter().filter(|v| v.is_finite()) {
                count += 1;
                s[0] += v.abs();
                s[1] += v * v;
                s[2] += v.powi(3);
                s[3] += v.powi(4);
                max = max.max(v);
                min = min.min(v);
            }
            (count, s, max, min)
        })
        .collect();
    let (mut count, mut s) = (0usize, [-0.0; 4]);
    let (mut max, mut min) = (f64::NEG_INFINITY, f64::INFINITY);
    for (c, p, hi, lo) in parts {
        count += c;
        for k in 0..4 {
            s[k] += p[k];
        }
        max = max.max(hi);
        min = min.min(lo);
    }
    let [s1, s2, s3, s4] = s;
    let n = count as f64;
    let m2 = s2 / n;
    let sq = m2.sqrt();
    let (ssk, sku) = if sq > 0.0 {
        (s3 / n / sq.powi(3), s4 / n / (m2 * m2))
    } else {
        (0.0, 0.0)
    };
    let (sp, sv) = (max, -min);
    HeightParameters {
        valid_points: count,
        sa: s1 / n,
        sq,
        ssk,
        sku,
        sp,
        sv,
        sz: sp + sv,
    }
}

/// All parameters of a map already levelled ([`level_in_place`]).
pub fn roughness_levelled(nx: usize, ny: usize, lz: &[f64], opts: &FeatureOptions) -> Roughness {
    let h = height_parameters(lz);
    let threshold = opts.wolf_fraction * h.sz;
    let peaks = significant_peaks(nx, ny, lz, threshold, opts.exclude_border);
    let pits = significant_pits(nx, ny, lz, threshold, opts.exclude_border);
    let top5 = |v: &[f64]| -> Option<f64> {
        let k = v.len().min(5);
        (k > 0).then(|| v[..k].iter().sum::<f64>() / k as f64)
    };
    let (s5p, s5v) = (top5(&peaks), top5(&pits));
    Roughness {
        valid_points: h.valid_points,
        invalid_points: lz.len() - h.valid_points,
        sa: h.sa,
        sq: h.sq,
        ssk: h.ssk,
        sku: h.sku,
        sp: h.sp,
        sv: h.sv,
        sz: h.sz,
        s5p,
        s5v,
        s10z: s5p.zip(s5v).map(|(a, b)| a + b),
        peaks_found: peaks.len(),
        pits_found: pits.len(),
    }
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

/// Depths of the significant pits (the peaks of −z), deepest first.
pub fn significant_pits(
    nx: usize,
    ny: usize,
    z: &[f64],
    threshold: f64,
    exclude_border: bool,
) -> Vec<f64> {
    significant_features(nx, ny, z, -1.0, threshold, exclude_border)
}

/// Bytes per point of the event records held beside the labels before the
/// segmentation works in bands of height instead (see `significant_features`).
pub const EVENT_BYTES_PER_PIXEL: usize = 2;

/// Bytes per peak of the segmentation: its order key, union–find parent and link.
pub const PEAK_BYTES: usize = 16;

/// An order key after every valid one: a pixel off the map or invalid.
const HOLE: u64 = u64::MAX;
/// No pixel, basin or link; the label of an invalid pixel.
const NONE: u32 = u32::MAX;
/// Label bits: a steepest-ascent pointer (a pixel index) or a peak's number.
const ID: u32 = (1 << 28) - 1;
/// Label bit of a pixel whose higher neighbours form two groups or more.
const SADDLE: u32 = 1 << 30;
/// Label bit of a resolved basin: the ID bits are its peak's number.
const BASIN: u32 = 1 << 31;
/// Label of a local maximum before it is numbered.
const PEAK: u32 = BASIN | ID;
/// Link of a peak whose prominence passes the threshold.
const SIGNIFICANT: u32 = u32::MAX - 1;
/// Smallest event buffer of the bands (records).
const RECORDS_MIN: usize = 1 << 12;

/// Order key of a height: ascending keys are descending heights (`total_cmp`
/// reversed). With the pixel index, (key, index) is the total order of the descending
/// flood: smaller is higher, equal heights fall to the lower index.
fn order_key(h: f64) -> u64 {
    let b = h.to_bits();
    !(if b >> 63 == 1 { !b } else { b | (1 << 63) })
}

/// The height of an order key (the exact inverse of [`order_key`]).
fn key_height(k: u64) -> f64 {
    let m = !k;
    f64::from_bits(if m >> 63 == 1 { m & !(1 << 63) } else { !m })
}

/// Offsets (dx, dy) of the eight neighbours in their fixed order, which is also their
/// raster order: the row above left to right, left, right, the row below.
const AROUND: [(isize, isize); 8] = [
    (-1, -1),
    (0, -1),
    (1, -1),
    (-1, 0),
    (1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
];

/// Connected groups among the higher neighbours of a pixel, by their mask (bit m for
/// `AROUND[m]`); neighbours that touch (8-neighbourhood) are connected. When the
/// higher neighbours form one group they were joined before the flood reaches the
/// pixel, which then joins nothing.
const UPPER_GROUPS: [u8; 256] = {
    let mut t = [0u8; 256];
    let mut mask = 0;
    while mask < 256 {
        let mut seen = 0u32;
        let mut m = 0;
        while m < 8 {
            if mask >> m & 1 == 1 && seen >> m & 1 == 0 {
                t[mask] += 1;
                let mut stack = 1u32 << m;
                seen |= 1 << m;
                while stack != 0 {
                    let a = stack.trailing_zeros() as usize;
                    stack &= stack - 1;
                    let mut b = 0;
                    while b < 8 {
                        let touch = (AROUND[a].0 - AROUND[b].0).abs() <= 1
                            && (AROUND[a].1 - AROUND[b].1).abs() <= 1;
                        if touch && mask >> b & 1 == 1 && seen >> b & 1 == 0 {
                            seen |= 1 << b;
                            stack |= 1 << b;
                        }
                        b += 1;
                    }
                }
            }
            m += 1;
        }
        mask += 1;
    }
    t
};

/// One sign of one map, as the segmentation sees it.
struct Surface<'a> {
    nx: usize,
    ny: usize,
    z: &'a [f64],
    sign: f64,
}

impl Surface<'_> {
    /// Keys of row `r` into `out` (nx + 2 pad entries: `pad` of `HOLE` either side),
    /// all `HOLE` off the map.
    fn key_row(&self, r: isize, pad: usize, out: &mut [u64]) {
        out.fill(HOLE);
        if r >= 0 && (r as usize) < self.ny {
            let row = &self.z[r as usize * self.nx..][..self.nx];
            for (o, &v) in out[pad..pad + self.nx].iter_mut().zip(row) {
                *o = if v.is_finite() {
                    order_key(self.sign * v)
                } else {
                    HOLE
                };
            }
        }
    }
}

/// Five rows of a raster (order keys or labels) around the row of a scan (iy − 2 to
/// iy + 2), each padded by two entries either side: the 5 × 5 window of every pixel of
/// the row.
struct Ring<T> {
    rows: [Vec<T>; 5],
    /// The row held in each slot.
    held: [isize; 5],
}

impl<T: Copy> Ring<T> {
    fn new(nx: usize, pad: T) -> Self {
        Self {
            rows: std::array::from_fn(|_| vec![pad; nx + 4]),
            held: [isize::MIN; 5],
        }
    }

    /// Make rows iy − 2 to iy + 2 present (`fill(r, slot)` writes row r, padding
    /// included, when it is not held yet); returns them in order.
    fn around(&mut self, iy: usize, mut fill: impl FnMut(isize, &mut [T])) -> [&[T]; 5] {
        for r in iy as isize - 2..=iy as isize + 2 {
            let slot = r.rem_euclid(5) as usize;
            if self.held[slot] != r {
                fill(r, &mut self.rows[slot]);
                self.held[slot] = r;
            }
        }
        std::array::from_fn(
            |k| &self.rows[(iy as isize - 2 + k as isize).rem_euclid(5) as usize][..],
        )
    }
}

/// Whether the neighbour at position m of `AROUND`, of key `kj`, precedes its centre
/// of key `ki` in the flood: neighbours before it in raster order (m < 4) also when
/// equal.
fn precedes(kj: u64, ki: u64, m: usize) -> bool {
    kj < ki || (kj == ki && m < 4)
}

/// The event at the centre of a 5 × 5 window (keys `w`, basins `b`, centre (2, 2)), if
/// it is one: the basins of its higher neighbours (two or more, in neighbour order of
/// first occurrence) into `met`; returns how many, 0 when they are fewer or were
/// already one region before the flood reaches it (the flood reaching each higher
/// neighbour joined all the basins above that neighbour): such a pixel joins nothing.
fn event(w: &[[u64; 5]; 5], b: &[[u32; 5]; 5], met: &mut [u32; 8]) -> usize {
    let at = |(dx, dy): (isize, isize), (cx, cy): (usize, usize)| {
        ((cx as isize + dx) as usize, (cy as isize + dy) as usize)
    };
    let ki = w[2][2];
    let mut k = 0;
    let mut upper = [(0, 0); 8];
    let mut nu = 0;
    for (m, &d) in AROUND.iter().enumerate() {
        let (x, y) = at(d, (2, 2));
        if precedes(w[y][x], ki, m) {
            upper[nu] = (x, y);
            nu += 1;
            if !met[..k].contains(&b[y][x]) {
                met[k] = b[y][x];
                k += 1;
            }
        }
    }
    if k < 2 {
        return 0;
    }
    // Each higher neighbour joined the basins above it: the groups of `met` it joined,
    // as bit sets.
    let bit = |q: u32| {
        met[..k]
            .iter()
            .position(|&m| m == q)
            .map_or(0, |p| 1u8 << p)
    };
    let mut joined = [0u8; 8];
    for (j, &(jx, jy)) in upper[..nu].iter().enumerate() {
        let kj = w[jy][jx];
        for (m, &d) in AROUND.iter().enumerate() {
            let (x, y) = at(d, (jx, jy));
            if precedes(w[y][x], kj, m) {
                joined[j] |= bit(b[y][x]);
            }
        }
    }
    // One region when every basin is reached from the first through the joins.
    let all = (1u16 << k) - 1;
    let mut reach = 1u16;
    loop {
        let before = reach;
        for &g in &joined[..nu] {
            if g as u16 & reach != 0 {
                reach |= g as u16;
            }
        }
        if reach == all {
            return 0;
        }
        if reach == before {
            return k;
        }
    }
}

/// The 5 × 5 window of keys around column `ix` of the rows from [`Ring::around`].
fn window(rows: &[&[u64]; 5], ix: usize) -> [[u64; 5]; 5] {
    rows.map(|r| r[ix..ix + 5].try_into().expect("five keys"))
}

/// The 5 × 5 window of basins around column `ix` of the label rows from
/// [`Ring::around`].
fn basin_window(rows: &[&[u32]; 5], ix: usize) -> [[u32; 5]; 5] {
    rows.map(|r| std::array::from_fn(|x| r[ix + x] & ID))
}

/// Bands of rows of a map: `count` (at least one, at most one a row) of nearly equal
/// height, top to bottom.
fn row_bands(ny: usize, count: usize) -> Vec<Range<usize>> {
    let count = count.clamp(1, ny.max(1));
    (0..count)
        .map(|b| b * ny / count..(b + 1) * ny / count)
        .collect()
}

/// Points below which a map is segmented in one band of rows.
pub const BANDED_POINTS: usize = 1 << 18;

/// Bands of rows per thread of the pool for the segmentation of a large map (the
/// results do not depend on the bands; more bands than threads even out their costs).
const BANDS_PER_THREAD: usize = 4;

/// Fewest rows of a band: each band holds a few rows of its own beside its labels (the
/// window rings, the rows around it), a small part of a band this high.
const BAND_ROWS_MIN: usize = 64;

/// The bands of rows in which an nx × ny map is segmented: one for a small map, else
/// [`BANDS_PER_THREAD`] per thread of the current rayon pool, of at least
/// [`BAND_ROWS_MIN`] rows.
fn segment_bands(nx: usize, ny: usize) -> Vec<Range<usize>> {
    let count = if nx * ny < BANDED_POINTS {
        1
    } else {
        (BANDS_PER_THREAD * rayon::current_num_threads()).min(ny / BAND_ROWS_MIN)
    };
    row_bands(ny, count)
}

/// `v` (an nx-wide raster) cut into the rows of each band.
fn split_bands<'v, T>(mut v: &'v mut [T], nx: usize, bands: &[Range<usize>]) -> Vec<&'v mut [T]> {
    bands
        .iter()
        .map(|rows| {
            let (head, tail) = std::mem::take(&mut v).split_at_mut(rows.len() * nx);
            v = tail;
            head
        })
        .collect()
}

/// Steepest ascent in raster order: every pixel points to its highest neighbour when
/// that is higher than itself; a pixel with none is a peak; a pixel whose higher
/// neighbours form two groups or more ([`UPPER_GROUPS`]) is marked `SADDLE`.
/// Following the pointers (with path compression) then labels every valid pixel
/// `BASIN | peak number` (invalid ones `NONE`), the marks kept; the peaks are numbered
/// in raster order. Returns the labels and the order key of each peak.
///
/// Each band of rows is done on its own: its pointers, then its pixels followed as far
/// as the band goes (a path leaves a band through the row just above or below it);
/// then the labels of the rows around each band are resolved (read only) and the
/// paths that left a band take the label where they left it.
fn basins(s: &Surface, bands: &[Range<usize>]) -> (Vec<u32>, Vec<u64>) {
    let (nx, ny) = (s.nx, s.ny);
    // A large zeroed allocation comes from the system untouched; [`ascent`] writes
    // every label in its band, so its pages are first touched on the pool, not filled
    // on one thread (a small one may be reused memory, zeroed by the allocator).
    let mut label = vec![0u32; nx * ny];
    let peaks: Vec<Vec<u64>> = split_bands(&mut label, nx, bands)
        .into_par_iter()
        .zip(bands)
        .map(|(part, rows)| ascent(s, rows.clone(), part))
        .collect();
    // The number of each band's first peak.
    let first: Vec<u32> = peaks
        .iter()
        .scan(0, |count, band| {
            let at = *count;
            *count += band.len() as u32;
            Some(at)
        })
        .collect();
    let mut keys = Vec::with_capacity(peaks.iter().map(Vec::len).sum());
    for band in peaks {
        keys.extend(band);
    }
    split_bands(&mut label, nx, bands)
        .into_par_iter()
        .zip(bands)
        .zip(first)
        .for_each(|((part, rows), first)| climb_within(part, rows.start * nx, first));
    let resolve = |label: &[u32], r: usize| -> Vec<u32> {
        (r * nx..(r + 1) * nx)
            .map(|j| {
                let mut l = label[j];
                if l == NONE {
                    return NONE;
                }
                while l & BASIN == 0 {
                    l = label[(l & ID) as usize];
                }
                l & !SADDLE
            })
            .collect()
    };
    let edges: Vec<(Vec<u32>, Vec<u32>)> = bands
        .par_iter()
        .map(|rows| {
            let above = if rows.start > 0 {
                resolve(&label, rows.start - 1)
            } else {
                Vec::new()
            };
            let below = if rows.end < ny {
                resolve(&label, rows.end)
            } else {
                Vec::new()
            };
            (above, below)
        })
        .collect();
    split_bands(&mut label, nx, bands)
        .into_par_iter()
        .zip(bands)
        .zip(&edges)
        .for_each(|((part, rows), (above, below))| {
            let (start, end) = (rows.start * nx, rows.end * nx);
            for l in part.iter_mut() {
                if *l == NONE || *l & BASIN != 0 {
                    continue;
                }
                let j = (*l & ID) as usize;
                let root = if j < start {
                    above[j + nx - start]
                } else {
                    below[j - end]
                };
                *l = root | (*l & SADDLE);
            }
        });
    (label, keys)
}

/// The steepest-ascent pointers of the rows `rows` (their labels `part`): a pointer
/// (a pixel index) and the `SADDLE` mark, or `PEAK`; returns the order keys of the
/// peaks in raster order.
fn ascent(s: &Surface, rows: Range<usize>, part: &mut [u32]) -> Vec<u64> {
    let nx = s.nx;
    let mut peaks = Vec::new();
    let (mut up, mut mid, mut down) = (vec![HOLE; nx + 2], vec![HOLE; nx + 2], vec![HOLE; nx + 2]);
    let offset: [isize; 8] = AROUND.map(|(dx, dy)| dy * nx as isize + dx);
    s.key_row(rows.start as isize - 1, 1, &mut up);
    s.key_row(rows.start as isize, 1, &mut mid);
    for iy in rows.clone() {
        s.key_row(iy as isize + 1, 1, &mut down);
        let row = &mut part[(iy - rows.start) * nx..][..nx];
        for (ix, l) in row.iter_mut().enumerate() {
            let ki = mid[ix + 1];
            if ki == HOLE {
                *l = NONE;
                continue;
            }
            let around = [
                up[ix],
                up[ix + 1],
                up[ix + 2],
                mid[ix],
                mid[ix + 2],
                down[ix],
                down[ix + 1],
                down[ix + 2],
            ];
            // Neighbours before the pixel in raster order precede it also when equal.
            let mask = (around[0] <= ki) as u8
                | ((around[1] <= ki) as u8) << 1
                | ((around[2] <= ki) as u8) << 2
                | ((around[3] <= ki) as u8) << 3
                | ((around[4] < ki) as u8) << 4
                | ((around[5] < ki) as u8) << 5
                | ((around[6] < ki) as u8) << 6
                | ((around[7] < ki) as u8) << 7;
            if mask == 0 {
                *l = PEAK;
                peaks.push(ki);
                continue;
            }
            // The highest neighbour: a strict minimum in raster order keeps the first of
            // equal keys, the lowest index, as the flood order does.
            let (mut best, mut at) = (around[0], 0);
            for (m, &k) in around.iter().enumerate().skip(1) {
                if k < best {
                    best = k;
                    at = m;
                }
            }
            let saddle = if UPPER_GROUPS[mask as usize] >= 2 {
                SADDLE
            } else {
                0
            };
            *l = ((iy * nx + ix) as isize + offset[at]) as u32 | saddle;
        }
        std::mem::swap(&mut up, &mut mid);
        std::mem::swap(&mut mid, &mut down);
    }
    peaks
}

/// Number the peaks of one band's labels (`part`, its first pixel `start`) in raster
/// order from `first`, then follow the pointers with path compression: a path that
/// ends at a peak leaves `BASIN | peak` on its pixels, one that leaves the band the
/// pixel where it leaves (the marks kept).
fn climb_within(part: &mut [u32], start: usize, first: u32) {
    for (number, l) in (first..).zip(part.iter_mut().filter(|l| **l == PEAK)) {
        *l = BASIN | number;
    }
    let len = part.len();
    let inside = |j: usize| j.checked_sub(start).filter(|&k| k < len);
    for i in 0..len {
        let l = part[i];
        if l == NONE || l & BASIN != 0 {
            continue;
        }
        let mut c = i;
        let end = loop {
            let l = part[c];
            if l & BASIN != 0 {
                break l & !SADDLE;
            }
            match inside((l & ID) as usize) {
                Some(k) => c = k,
                None => break l & ID,
            }
        };
        let mut c = i;
        while part[c] & BASIN == 0 {
            let next = (part[c] & ID) as usize;
            part[c] = end | (part[c] & SADDLE);
            match inside(next) {
                Some(k) => c = k,
                None => break,
            }
        }
    }
}

fn find(parent: &mut [u32], mut a: u32) -> u32 {
    while parent[a as usize] != a {
        let p = parent[a as usize];
        parent[a as usize] = parent[p as usize];
        a = parent[a as usize];
    }
    a
}

/// An event of the flood: a pixel where two or more basins above it meet and that may
/// join their regions. One record holds three of its basins (first occurrence in
/// neighbour order, unused slots `NONE`); a pixel with more has two or three records:
/// [key >> 32, key as u32, index << 2 | record number, basin, basin, basin]. Sorting
/// the records sorts the events in flood order with their records in sequence.
type Record = [u32; 6];

fn records(key: u64, at: usize, met: &[u32], mut put: impl FnMut(Record)) {
    for (seq, part) in met.chunks(3).enumerate() {
        let b = |k: usize| part.get(k).copied().unwrap_or(NONE);
        put([
            (key >> 32) as u32,
            key as u32,
            (at as u32) << 2 | seq as u32,
            b(0),
            b(1),
            b(2),
        ]);
    }
}

/// (key, pixel index) of a record.
fn record_place(r: &Record) -> (u64, usize) {
    ((r[0] as u64) << 32 | r[1] as u64, (r[2] >> 2) as usize)
}

/// Two sorted record slices, merged.
fn merged<'r>(a: &'r [Record], b: &'r [Record]) -> impl Iterator<Item = &'r Record> {
    let (mut i, mut j) = (0, 0);
    std::iter::from_fn(move || {
        let from_a = match (a.get(i), b.get(j)) {
            (Some(x), Some(y)) => x <= y,
            (Some(_), None) => true,
            (None, Some(_)) => false,
            (None, None) => return None,
        };
        if from_a {
            i += 1;
            Some(&a[i - 1])
        } else {
            j += 1;
            Some(&b[j - 1])
        }
    })
}

/// The union–find over peaks and what the flood records for each peak.
struct Regions {
    /// The order key of each peak.
    key: Vec<u64>,
    parent: Vec<u32>,
    link: Vec<u32>,
    threshold: f64,
}

impl Regions {
    /// A peak's place in the flood order: its key, then its number (the numbers are in
    /// raster order, as the pixels are).
    fn place(&self, p: u32) -> (u64, u32) {
        (self.key[p as usize], p)
    }

    /// The flood reaches the event pixel of key `key` whose higher neighbours lie in the
    /// basins `list`: their regions join, the region of the highest peak survives.
    fn join(&mut self, key: u64, list: &[u32]) {
        let mut roots = [NONE; 8];
        let mut across = [NONE; 8];
        let mut nr = 0;
        for &b in list {
            let r = find(&mut self.parent, b);
            if !roots[..nr].contains(&r) {
                roots[nr] = r;
                across[nr] = b;
                nr += 1;
            }
        }
        if nr < 2 {
            return;
        }
        let mut best = 0;
        for m in 1..nr {
            if self.place(roots[m]) < self.place(roots[best]) {
                best = m;
            }
        }
        let saddle = key_height(key);
        for m in (0..nr).filter(|&m| m != best) {
            let p = roots[m] as usize;
            self.parent[p] = roots[best];
            let prominence = key_height(self.key[p]) - saddle;
            self.link[p] = if prominence >= self.threshold {
                SIGNIFICANT
            } else {
                across[best]
            };
        }
    }

    /// Apply sorted event records (the records of one event consecutive).
    ///
    /// The records come in flood order, so the basins they name are anywhere in the
    /// map and, once the peaks outgrow the caches, every `find` waits for memory. So
    /// the parents of a record's basins are fetched when it enters a queue of
    /// 2 · [`AHEAD`] records, and their parents and keys [`AHEAD`] records before it is
    /// applied (on x86-64; elsewhere the queue only delays): on a 16384² map
    /// (12 M peaks, 30 M records) this halves the time of the flood's union–find,
    /// 5.1–5.4 s → 2.3–2.5 s.
    fn apply<'r>(&mut self, sorted: impl Iterator<Item = &'r Record>) {
        let mut list = [NONE; 8];
        let mut k = 0;
        let mut current: Option<(u64, usize)> = None;
        let mut ahead: std::collections::VecDeque<&Record> =
            std::collections::VecDeque::with_capacity(2 * AHEAD + 1);
        let mut sorted = sorted.fuse();
        loop {
            while ahead.len() < 2 * AHEAD {
                let Some(r) = sorted.next() else { break };
                for &b in &r[3..] {
                    prefetch(&self.parent, b as usize);
                }
                ahead.push_back(r);
            }
            let Some(r) = ahead.pop_front() else { break };
            // The record AHEAD places on: its basins' parents are in the cache by now;
            // fetch their parents and keys, the next steps of its `find`s.
            #[cfg(target_arch = "x86_64")]
            if let Some(next) = ahead.get(AHEAD - 1) {
                for &b in &next[3..] {
                    if let Some(&p) = self.parent.get(b as usize) {
                        prefetch(&self.parent, p as usize);
                        prefetch(&self.key, p as usize);
                    }
                }
            }
            let place = record_place(r);
            if current != Some(place) {
                if let Some((key, _)) = current {
                    self.join(key, &list[..k]);
                }
                current = Some(place);
                k = 0;
            }
            for &b in r[3..].iter().filter(|&&b| b != NONE) {
                list[k] = b;
                k += 1;
            }
        }
        if let Some((key, _)) = current {
            self.join(key, &list[..k]);
        }
    }
}

/// How many event records ahead of the one applied their union–find entries are
/// fetched.
const AHEAD: usize = 32;

/// A hint to bring `v[i]` into the cache (nothing when `i` is out of range, or off x86-64).
#[inline(always)]
fn prefetch<T>(v: &[T], i: usize) {
    #[cfg(target_arch = "x86_64")]
    if let Some(x) = v.get(i) {
        // SAFETY: a prefetch reads nothing the program sees and cannot fault; the
        // address is that of a live element.
        unsafe {
            std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
                (x as *const T).cast::<i8>(),
            )
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (v, i);
}

/// The significant peaks of `sign` · z (sign −1: the pits, as depths), highest first.
///
/// 1. Basins of steepest ascent ([`basins`]): every pixel labelled with its peak.
/// 2. The descending flood: when it reaches a pixel, the regions of its higher
///    neighbours join. A pixel's region is its basin's, so only pixels whose higher
///    neighbours lie in two basins or more can join anything, and the union–find runs
///    over peaks. Of those, a pixel whose higher neighbours touch one another (one
///    group) or had already joined their basins joins nothing; the others are the
///    events. At an event the region with the highest peak survives; the peak of every
///    other region gets its key saddle (this pixel) and, when its prominence is below
///    the threshold, a link to the survivor's basin next to the pixel (the first
///    neighbour in that region).
///
///    The events are found in one raster pass over the marked pixels of each band of
///    rows and their records written over the band's labels of the rows already passed
///    (those labels are no longer read), with at most the band's share of
///    [`EVENT_BYTES_PER_PIXEL`] per point beside them; then moved together, sorted and
///    applied. A map with more events (none measured: about 0.11 per point on rough
///    surfaces, room for 0.83) is done in bands of height instead: the labels are
///    computed again, and each band's events are collected by one pass over the marked
///    pixels into a buffer of that size, sorted and applied, band after band.
/// 3. Every peak is owned by the first significant peak along its links (the motif it
///    is merged into); a motif touching the border is excluded when `exclude_border`.
///
/// Memory: the heights, one u32 label per point, [`PEAK_BYTES`] per peak and the
/// events beside the labels.
fn significant_features(
    nx: usize,
    ny: usize,
    z: &[f64],
    sign: f64,
    threshold: f64,
    exclude_border: bool,
) -> Vec<f64> {
    let extra = nx * ny * EVENT_BYTES_PER_PIXEL / std::mem::size_of::<Record>();
    let s = Surface { nx, ny, z, sign };
    segment(&s, threshold, exclude_border, extra, &segment_bands(nx, ny))
}

/// [`significant_features`] in the bands of rows `bands`, with at most `extra` event
/// records beside the labels.
fn segment(
    s: &Surface,
    threshold: f64,
    exclude_border: bool,
    extra: usize,
    bands: &[Range<usize>],
) -> Vec<f64> {
    let (nx, ny) = (s.nx, s.ny);
    let n = nx * ny;
    assert!(n <= 1 << 28, "map of {n} points");
    let (label, key) = basins(s, bands);
    let peaks = key.len();
    // The basin of every valid border pixel, before the labels are overwritten.
    let border: Vec<u32> = if exclude_border {
        (0..nx)
            .flat_map(|ix| [ix, (ny - 1) * nx + ix])
            .chain((0..ny).flat_map(|iy| [iy * nx, iy * nx + nx - 1]))
            .filter(|&i| label[i] != NONE)
            .map(|i| label[i] & ID)
            .collect()
    } else {
        Vec::new()
    };
    let mut regions = Regions {
        key,
        parent: (0..peaks as u32).collect(),
        link: vec![NONE; peaks],
        threshold,
    };
    match events_in_place(s, label, extra, bands) {
        Ok((mut arena, used, mut spill)) => {
            let inside = &mut arena.as_chunks_mut::<6>().0[..used];
            inside.par_sort_unstable();
            spill.sort_unstable();
            regions.apply(merged(inside, &spill));
        }
        Err(()) => banded(s, &mut regions, extra, bands),
    }
    // 3. Owners: the first significant peak along the links (a peak never merged has
    //    an infinite prominence).
    let Regions {
        key, parent, link, ..
    } = regions;
    let top_significant = f64::INFINITY >= threshold;
    let mut owner = parent;
    for (p, o) in owner.iter_mut().enumerate() {
        let significant = link[p] == SIGNIFICANT || (link[p] == NONE && top_significant);
        *o = if significant { p as u32 } else { NONE };
    }
    let mut chain = Vec::new();
    for p in 0..peaks {
        chain.clear();
        let mut c = p;
        while owner[c] == NONE && link[c] != NONE {
            chain.push(c);
            c = link[c] as usize;
        }
        let o = owner[c];
        for &x in &chain {
            owner[x] = o;
        }
    }
    let mut touches = vec![false; if exclude_border { peaks } else { 0 }];
    for &b in &border {
        let o = owner[b as usize];
        if o != NONE {
            touches[o as usize] = true;
        }
    }
    let mut heights: Vec<f64> = (0..peaks)
        .filter(|&p| owner[p] == p as u32 && !(exclude_border && touches[p]))
        .map(|p| key_height(key[p]))
        .collect();
    heights.sort_by(|a, b| b.total_cmp(a));
    heights
}

/// The events of the whole map, each band of rows in one raster pass over its marked
/// pixels ([`band_events`]), their records written over the band's labels already read
/// and the rest, at most the band's share of `extra`, beside them; then the records of
/// the bands moved together to the start of the array (the first `used` records of the
/// returned array), those beside the labels after them. Err when a band has more.
#[allow(clippy::type_complexity)]
fn events_in_place(
    s: &Surface,
    mut label: Vec<u32>,
    extra: usize,
    bands: &[Range<usize>],
) -> Result<(Vec<u32>, usize, Vec<Record>), ()> {
    let (nx, ny) = (s.nx, s.ny);
    // The labels of the two rows either side of each band, which its neighbours
    // overwrite.
    let halos: Vec<[Vec<u32>; 2]> = bands
        .iter()
        .map(|rows| {
            let above = rows.start.saturating_sub(2)..rows.start;
            let below = rows.end..(rows.end + 2).min(ny);
            [above, below].map(|r| label[r.start * nx..r.end * nx].to_vec())
        })
        .collect();
    let found: Vec<Option<(usize, Vec<Record>)>> = split_bands(&mut label, nx, bands)
        .into_par_iter()
        .zip(bands)
        .zip(&halos)
        .map(|((part, rows), halo)| {
            band_events(s, part, rows.clone(), halo, extra * rows.len() / ny.max(1))
        })
        .collect();
    drop(halos);
    let (mut used, mut spill) = (0usize, Vec::new());
    for (rows, band) in bands.iter().zip(found) {
        let (k, beside) = band.ok_or(())?;
        let from = rows.start * nx;
        label.copy_within(from..from + 6 * k, 6 * used);
        used += k;
        spill.extend(beside);
    }
    Ok((label, used, spill))
}

/// The events of the rows `rows` (their labels `part`; `halo` the labels of the two
/// rows above and below the band) in one raster pass over the marked pixels, the
/// window of labels read from a ring of five rows. The records go over the band's
/// labels of the rows already passed, the rest (at most `extra`) beside them. Returns
/// how many records were written over the labels and those beside them, None when
/// there are more.
fn band_events(
    s: &Surface,
    part: &mut [u32],
    rows: Range<usize>,
    halo: &[Vec<u32>; 2],
    extra: usize,
) -> Option<(usize, Vec<Record>)> {
    let (nx, ny) = (s.nx, s.ny);
    let top = rows.start.saturating_sub(2);
    let mut keys = Ring::new(nx, HOLE);
    let mut labels = Ring::new(nx, NONE);
    let (mut used, mut spill) = (0usize, Vec::new());
    let mut met = [NONE; 8];
    for iy in rows.clone() {
        let ks = keys.around(iy, |r, out| s.key_row(r, 2, out));
        let ls = labels.around(iy, |r, out| {
            out.fill(NONE);
            if r < 0 || r as usize >= ny {
                return;
            }
            let r = r as usize;
            let src = if r < rows.start {
                &halo[0][(r - top) * nx..]
            } else if r >= rows.end {
                &halo[1][(r - rows.end) * nx..]
            } else {
                &part[(r - rows.start) * nx..]
            };
            out[2..2 + nx].copy_from_slice(&src[..nx]);
        });
        // An event reads the labels of two rows either side: the band's rows before
        // iy − 2 are free, the records go there.
        let free = (iy.saturating_sub(2).max(rows.start) - rows.start) * nx;
        let (arena, _) = part[..free].as_chunks_mut::<6>();
        for ix in 0..nx {
            let l = ls[2][ix + 2];
            if l == NONE || l & SADDLE == 0 {
                continue;
            }
            let w = window(&ks, ix);
            let k = event(&w, &basin_window(&ls, ix), &mut met);
            if k == 0 {
                continue;
            }
            let mut overflow = false;
            records(w[2][2], iy * nx + ix, &met[..k], |rec| {
                if used < arena.len() {
                    arena[used] = rec;
                    used += 1;
                } else if spill.len() < extra {
                    spill.push(rec);
                } else {
                    overflow = true;
                }
            });
            if overflow {
                return None;
            }
        }
    }
    Some((used, spill))
}

/// The flood in bands of height, for maps with more events than fit beside the
/// labels: each band's events are collected into a buffer of `capacity` records by one
/// pass over the marked pixels, sorted and applied. A band ends where its buffer
/// fills.
fn banded(s: &Surface, regions: &mut Regions, capacity: usize, bands: &[Range<usize>]) {
    let nx = s.nx;
    let (label, _) = basins(s, bands);
    let capacity = capacity.max(RECORDS_MIN);
    let mut buffer: Vec<Record> = Vec::with_capacity(capacity);
    let mut keys = Ring::new(nx, HOLE);
    let mut labels = Ring::new(nx, NONE);
    let mut met = [NONE; 8];
    let mut lo: (u64, usize) = (0, 0);
    let end: (u64, usize) = (HOLE, 0);
    while lo < end {
        let mut hi = end;
        buffer.clear();
        for iy in 0..s.ny {
            let rows = keys.around(iy, |r, out| s.key_row(r, 2, out));
            let ls = labels.around(iy, |r, out| {
                out.fill(NONE);
                if (0..s.ny as isize).contains(&r) {
                    out[2..2 + nx].copy_from_slice(&label[r as usize * nx..][..nx]);
                }
            });
            for ix in 0..nx {
                let i = iy * nx + ix;
                let ki = rows[2][ix + 2];
                if label[i] == NONE || label[i] & SADDLE == 0 || (ki, i) < lo || (ki, i) >= hi {
                    continue;
                }
                let w = window(&rows, ix);
                let k = event(&w, &basin_window(&ls, ix), &mut met);
                if k == 0 {
                    continue;
                }
                if buffer.len() + 3 > capacity {
                    // The band ends at the event that starts the upper half.
                    buffer.sort_unstable();
                    let mut cut = buffer.len() / 2;
                    while cut > 0 && record_place(&buffer[cut - 1]) == record_place(&buffer[cut]) {
                        cut -= 1;
                    }
                    hi = record_place(&buffer[cut]);
                    buffer.truncate(cut);
                    if (ki, i) >= hi {
                        continue;
                    }
                }
                records(ki, i, &met[..k], |rec| buffer.push(rec));
            }
        }
        buffer.sort_unstable();
        regions.apply(buffer.iter());
        lo = hi;
    }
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
    fn segmentation_in_height_bands_finds_the_known_bumps_and_pits() {
        let bumps = [5.0, 4.0, 3.5, 3.0, 2.5, 2.0, 1.8];
        let pits = [-6.0, -4.5, -4.0, -3.0, -2.6, -1.5];
        let (nx, ny, z, centres) = lattice(&bumps, &pits);
        let lz = level(nx, ny, 1.0, 1.0, &z).unwrap();
        let threshold = FeatureOptions::default().wolf_fraction * height_parameters(&lz).sz;
        // The rough background has more events than one band holds, and none fit
        // beside the labels of the first rows: the flood goes in several bands.
        let one = row_bands(ny, 1);
        let surface = |sign| Surface {
            nx,
            ny,
            z: &lz,
            sign,
        };
        let s = surface(1.0);
        let all = events_in_place(&s, basins(&s, &one).0, nx * ny, &one).expect("room for all");
        assert!(all.1 + all.2.len() > RECORDS_MIN, "{} records", all.1);
        assert!(events_in_place(&s, basins(&s, &one).0, 0, &one).is_err());
        let peaks = segment(&s, threshold, true, 0, &one);
        let depths = segment(&surface(-1.0), threshold, true, 0, &one);
        let s5p: f64 = (0..5).map(|k| lz[centres[k]]).sum::<f64>() / 5.0;
        let s5v: f64 = -(0..5).map(|k| lz[centres[bumps.len() + k]]).sum::<f64>() / 5.0;
        assert!((peaks[..5].iter().sum::<f64>() / 5.0 - s5p).abs() < 1e-12);
        assert!((depths[..5].iter().sum::<f64>() / 5.0 - s5v).abs() < 1e-12);
        assert!((18..50).contains(&peaks.len()), "{}", peaks.len());
        assert!((18..50).contains(&depths.len()), "{}", depths.len());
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

    /// A rough map with bumps, pits, plateaus and holes: smoothed noise quantised to
    /// steps (ties between neighbours, as int16 data has), Gaussian bumps and pits,
    /// scattered dropouts, a rectangular hole and one invalid row.
    fn holed_map(nx: usize, ny: usize, seed: u64) -> Vec<f64> {
        let mut r = crate::rng::Rng::new(seed);
        let white: Vec<f64> = (0..nx * ny).map(|_| r.normal()).collect();
        let mut z: Vec<f64> = (0..nx * ny)
            .map(|i| {
                let (x, y) = (i % nx, i / nx);
                let mut s = 0.0;
                for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    s += white[(y + dy).min(ny - 1) * nx + (x + dx).min(nx - 1)];
                }
                s
            })
            .collect();
        for k in 0..40 {
            let h = if k % 2 == 0 { 6.0 } else { -6.0 } * (0.5 + r.uniform());
            let (cx, cy) = (r.uniform() * nx as f64, r.uniform() * ny as f64);
            bump(nx, ny, &mut z, cx, cy, h, 2.0 + 3.0 * r.uniform());
        }
        for v in z.iter_mut() {
            *v = (*v * 4.0).round() / 4.0;
            if r.uniform() < 0.02 {
                *v = f64::NAN;
            }
        }
        for y in ny / 3..ny / 3 + 9 {
            z[y * nx + nx / 2..y * nx + nx / 2 + 13].fill(f64::NAN);
        }
        z[(ny / 2) * nx..(ny / 2 + 1) * nx].fill(f64::NAN);
        z
    }

    fn pool(threads: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool")
    }

    #[test]
    fn segmentation_in_bands_of_rows_is_the_serial_one_bit_for_bit() {
        let (nx, ny) = (157, 203);
        let z = holed_map(nx, ny, 11);
        let lz = level(nx, ny, 1.0, 1.0, &z).unwrap();
        let threshold = 0.05 * height_parameters(&lz).sz;
        let bits = |v: Vec<f64>| v.into_iter().map(f64::to_bits).collect::<Vec<u64>>();
        let extra = nx * ny * EVENT_BYTES_PER_PIXEL / std::mem::size_of::<Record>();
        let (serial, parallel) = (pool(1), pool(2));
        for sign in [1.0, -1.0] {
            let s = Surface {
                nx,
                ny,
                z: &lz,
                sign,
            };
            let one = row_bands(ny, 1);
            let reference = serial.install(|| basins(&s, &one));
            for exclude_border in [true, false] {
                let want = serial.install(|| segment(&s, threshold, exclude_border, extra, &one));
                assert!(want.len() >= 5, "{} features", want.len());
                // The height-band flood (no room beside the labels) is the same flood.
                let flood = serial.install(|| segment(&s, threshold, exclude_border, 0, &one));
                assert_eq!(bits(flood), bits(want.clone()));
                // Bands of one row, of two, uneven bands, on one and two threads.
                for count in [2, 3, 7, 64, ny / 2, ny] {
                    let bands = row_bands(ny, count);
                    assert_eq!(bands.len(), count);
                    let (label, key) = parallel.install(|| basins(&s, &bands));
                    assert!(label == reference.0 && key == reference.1, "{count} bands");
                    // Both floods are taken: the records in place (bands of eight rows
                    // or more have room over their labels), and in height bands.
                    let in_place = events_in_place(&s, label.clone(), extra, &bands).is_ok();
                    assert!(in_place || ny / count < 8, "{count} bands");
                    assert!(events_in_place(&s, label, 0, &bands).is_err());
                    for (p, extra) in [(&serial, extra), (&parallel, extra), (&parallel, 0)] {
                        let got =
                            p.install(|| segment(&s, threshold, exclude_border, extra, &bands));
                        assert_eq!(bits(got), bits(want.clone()), "{count} bands, sign {sign}");
                    }
                }
            }
        }
    }

    #[test]
    fn parameters_do_not_depend_on_the_threads_and_a_plane_levels_to_zero() {
        // Larger than one chunk of the sums (three chunks of rows, three of points).
        let (nx, ny) = (800, 700);
        assert!(nx * ny > 2 * SUM_CHUNK_POINTS && ny > 2 * sum_chunk_rows(nx));
        let z = holed_map(nx, ny, 5);
        let opts = FeatureOptions::default();
        let one = pool(1)
            .install(|| roughness(nx, ny, 1e-6, 1e-6, &z, &opts))
            .unwrap();
        let two = pool(2)
            .install(|| roughness(nx, ny, 1e-6, 1e-6, &z, &opts))
            .unwrap();
        assert_eq!(one, two);
        assert!(one.peaks_found >= 5 && one.pits_found >= 5, "{one:?}");
        assert_eq!(one.invalid_points, z.iter().filter(|v| v.is_nan()).count());
        // A tilted plane with holes: every chunk's rows at their own heights.
        let plane: Vec<f64> = (0..nx * ny)
            .map(|i| {
                let (x, y) = ((i % nx) as f64 * 2e-6, (i / nx) as f64 * 3e-6);
                if z[i].is_nan() {
                    f64::NAN
                } else {
                    4e-6 + 0.02 * x - 0.05 * y
                }
            })
            .collect();
        let lz = pool(2)
            .install(|| level(nx, ny, 2e-6, 3e-6, &plane))
            .unwrap();
        let largest = |v: &[f64]| {
            v.iter()
                .filter(|v| v.is_finite())
                .fold(0.0f64, |m, v| m.max(v.abs()))
        };
        let (worst, scale) = (largest(&lz), largest(&plane));
        // Rows levelled with another chunk's row numbers would be off by 0.05 · 3e-6 m a row.
        assert!(worst < 1e-10 * scale, "{worst} of {scale}");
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
