//! The ingest memory budget: bytes that the height maps being read and reduced at the
//! same time may hold together. A reader reserves a map's working set before it
//! allocates anything that size; parallel workers share one budget (a reservation waits
//! while others hold the bytes it needs and is refused at once when it could never fit);
//! the bytes come back when the reservation is dropped.
//!
//! Working set of a height map (measured by `benches/roughness.rs`, which prints the peak
//! resident set per megapixel of reading and reducing one map):
//! [`MAP_BYTES_PER_PIXEL`] per point for the heights and the segmentation, plus the raw
//! point size of X3P binary data (a margin: the reader decodes the point data chunk by
//! chunk as it is inflated and never holds it whole). The default budget is
//! [`DEFAULT_FRACTION`] of the machine's memory (`MemTotal` of /proc/meminfo).

use std::sync::{Condvar, Mutex};

/// Bytes per point of a height map while it is read and reduced: the f64 heights
/// (levelled in place, 8 B), the segmentation's label (4 B) and flood events beside it
/// (at most 2 B), and 16 B per peak (order key, union–find parent, link) with at most
/// one peak in four points (no two peaks are neighbours): at most 18 B; once the labels
/// are gone, 25 B per peak (with a border flag and a height): at most 14.25 B. The
/// measured peak of reading and reducing a 16384 × 16384 int16 X3P map is 12.7 bytes
/// per point, 12.6 at 8192 × 8192 (28.5 before the segmentation went linear;
/// `cargo bench --bench roughness`).
pub const MAP_BYTES_PER_PIXEL: u64 = 20;

/// Default share of the machine's memory that ingest may hold in height maps.
pub const DEFAULT_FRACTION: f64 = 0.5;

/// Budget used where /proc/meminfo cannot be read (4 GiB).
pub const FALLBACK_BYTES: u64 = 4 << 30;

/// Why a reservation was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OverBudget {
    pub needed: u64,
    pub budget: u64,
}

/// A shared memory budget (bytes).
#[derive(Debug)]
pub struct MemoryBudget {
    limit: u64,
    used: Mutex<u64>,
    freed: Condvar,
}

impl MemoryBudget {
    /// A budget of `limit` bytes.
    pub fn new(limit: u64) -> Self {
        Self {
            limit,
            used: Mutex::new(0),
            freed: Condvar::new(),
        }
    }

    /// `bytes` when given (`--memory-budget`), else [`Self::machine_default`].
    pub fn from_option(bytes: Option<u64>) -> Self {
        bytes.map_or_else(Self::machine_default, Self::new)
    }

    /// No limit (tests and single-file tools that have their own bound).
    pub fn unlimited() -> Self {
        Self::new(u64::MAX)
    }

    /// [`DEFAULT_FRACTION`] of this machine's memory, or [`FALLBACK_BYTES`].
    pub fn machine_default() -> Self {
        let total = std::fs::read_to_string("/proc/meminfo")
            .ok()
            .and_then(|t| mem_total(&t));
        Self::new(total.map_or(FALLBACK_BYTES, default_limit))
    }

    pub fn limit(&self) -> u64 {
        self.limit
    }

    /// Bytes currently reserved.
    pub fn in_use(&self) -> u64 {
        *self.used.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Reserve `bytes`, waiting while other reservations hold what is missing. Refused
    /// at once when `bytes` exceeds the whole budget.
    pub fn reserve(&self, bytes: u64) -> Result<Reservation<'_>, OverBudget> {
        if bytes > self.limit {
            return Err(OverBudget {
                needed: bytes,
                budget: self.limit,
            });
        }
        let mut used = self.used.lock().unwrap_or_else(|p| p.into_inner());
        while self.limit - *used < bytes {
            used = self.freed.wait(used).unwrap_or_else(|p| p.into_inner());
        }
        *used += bytes;
        Ok(Reservation {
            budget: self,
            bytes,
        })
    }
}

/// Bytes held from a [`MemoryBudget`]; given back on drop.
#[derive(Debug)]
pub struct Reservation<'a> {
    budget: &'a MemoryBudget,
    bytes: u64,
}

impl Reservation<'_> {
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    /// Hold `extra` bytes more; on refusal the bytes already held stay held, and the
    /// total asked for is what the error names. When the extra bytes are not free at
    /// once, the bytes held are given back while waiting for the whole total, so that
    /// two workers that each hold a part never wait for each other.
    pub fn grow(&mut self, extra: u64) -> Result<(), OverBudget> {
        let total = self.bytes.saturating_add(extra);
        let limit = self.budget.limit;
        if total > limit {
            return Err(OverBudget {
                needed: total,
                budget: limit,
            });
        }
        let mut used = self.budget.used.lock().unwrap_or_else(|p| p.into_inner());
        if limit - *used < extra {
            *used -= self.bytes;
            self.bytes = 0;
            self.budget.freed.notify_all();
            while limit - *used < total {
                used = self
                    .budget
                    .freed
                    .wait(used)
                    .unwrap_or_else(|p| p.into_inner());
            }
            *used += total;
        } else {
            *used += extra;
        }
        self.bytes = total;
        Ok(())
    }
}

impl Drop for Reservation<'_> {
    fn drop(&mut self) {
        let mut used = self.budget.used.lock().unwrap_or_else(|p| p.into_inner());
        *used -= self.bytes;
        self.budget.freed.notify_all();
    }
}

/// `MemTotal` of a /proc/meminfo text, in bytes.
pub fn mem_total(meminfo: &str) -> Option<u64> {
    let line = meminfo.lines().find(|l| l.starts_with("MemTotal:"))?;
    let mut it = line.split_whitespace().skip(1);
    let v: u64 = it.next()?.parse().ok()?;
    match it.next() {
        Some("kB") | None => v.checked_mul(1024),
        _ => None,
    }
}

/// The default budget for a machine with `total` bytes of memory.
pub fn default_limit(total: u64) -> u64 {
    (total as f64 * DEFAULT_FRACTION) as u64
}

/// Working set of an `nx` × `ny` height map whose raw points take `raw_bytes_per_point`
/// while they are decoded (saturating: a header may claim anything).
pub fn map_working_set(nx: u64, ny: u64, raw_bytes_per_point: u64) -> u64 {
    nx.saturating_mul(ny)
        .saturating_mul(MAP_BYTES_PER_PIXEL + raw_bytes_per_point)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn meminfo_total_and_the_default_fraction() {
        let t = "MemTotal:       24576000 kB\nMemFree:        1000 kB\n";
        assert_eq!(mem_total(t), Some(24_576_000 * 1024));
        assert_eq!(mem_total("MemFree: 3 kB\n"), None);
        assert_eq!(default_limit(1000), 500);
    }

    #[test]
    fn two_workers_measure_8192_maps_on_a_24_gb_machine() {
        // Issue 11: maps up to 8192 x 8192 (int16) are measured, two at a time, on 24 GB.
        let b = MemoryBudget::new(default_limit(24 * 1024 * 1024 * 1024));
        let one = map_working_set(8192, 8192, 2);
        let r1 = b.reserve(one).expect("first 8192 map fits");
        let r2 = b.reserve(one).expect("second 8192 map fits beside it");
        assert_eq!(b.in_use(), 2 * one);
        drop((r1, r2));
        assert_eq!(b.in_use(), 0);
        // A 16384 x 16384 map (5.9 GB bound, 3.4 GB measured) fits beside another one;
        // a third waits.
        let big = map_working_set(16384, 16384, 2);
        assert!(2 * big <= b.limit() && 3 * big > b.limit());
    }

    #[test]
    fn too_large_is_refused_at_once_and_names_both_sizes() {
        let b = MemoryBudget::new(1000);
        assert_eq!(
            b.reserve(1001).unwrap_err(),
            OverBudget {
                needed: 1001,
                budget: 1000
            }
        );
        let mut r = b.reserve(600).unwrap();
        assert_eq!(
            r.grow(500).unwrap_err(),
            OverBudget {
                needed: 1100,
                budget: 1000
            }
        );
        assert_eq!(b.in_use(), 600);
        r.grow(400).unwrap();
        assert_eq!(b.in_use(), 1000);
    }

    #[test]
    fn two_workers_growing_partial_reservations_do_not_deadlock() {
        // Each holds 30 of 100 and needs 60 more: one must let go while it waits.
        let b = Arc::new(MemoryBudget::new(100));
        let gate = Arc::new(std::sync::Barrier::new(2));
        let workers: Vec<_> = (0..2)
            .map(|_| {
                let (b, gate) = (Arc::clone(&b), Arc::clone(&gate));
                std::thread::spawn(move || {
                    let mut r = b.reserve(30).unwrap();
                    gate.wait();
                    r.grow(60).unwrap();
                    assert_eq!(r.bytes(), 90);
                })
            })
            .collect();
        for w in workers {
            w.join().unwrap();
        }
        assert_eq!(b.in_use(), 0);
    }

    #[test]
    fn a_reservation_waits_for_bytes_another_worker_gives_back() {
        let b = Arc::new(MemoryBudget::new(100));
        let held = b.reserve(80).unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        let b2 = Arc::clone(&b);
        let t = std::thread::spawn(move || {
            let r = b2.reserve(50).unwrap();
            tx.send(b2.in_use()).unwrap();
            drop(r);
        });
        // The second worker cannot proceed while 80 of 100 bytes are held.
        assert!(rx
            .recv_timeout(std::time::Duration::from_millis(100))
            .is_err());
        drop(held);
        assert_eq!(
            rx.recv_timeout(std::time::Duration::from_secs(10)).unwrap(),
            50
        );
        t.join().unwrap();
        assert_eq!(b.in_use(), 0);
    }
}
