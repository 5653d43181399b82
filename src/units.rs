//! Independent work units on the rayon pool, longest first.
//!
//! The fit's phases (sweep paths, refinement, profiles, predictions), the run's per-web
//! studies and Fig. 2 profiles, and the diagnosis's per-web fits and folds are a few to a
//! few dozen units of uneven length, and each phase waits for its last unit. Handed out
//! in input order, a long unit that comes last leaves the other workers idle until it
//! ends (measured on the eight-web fit: the profile phase ended 0.13 s after the first
//! worker ran out of units, 8 % of the fit's 1.53 s on 2 threads). Handed out longest
//! first from one shared counter (list scheduling in decreasing order, Graham 1969), the
//! idle tail is at most about the shortest unit.
//!
//! Every unit is computed by itself, so the results do not depend on the order or the
//! number of threads; they are returned in input order.

use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, PoisonError};

/// `f` over every unit on the current rayon pool, started in decreasing order of
/// `cost` (ties in input order); results in input order.
pub fn longest_first<T, R, C, F>(units: &[T], cost: C, f: F) -> Vec<R>
where
    T: Sync,
    R: Send,
    C: Fn(&T) -> f64,
    F: Fn(&T) -> R + Sync,
{
    let costs: Vec<f64> = units.iter().map(cost).collect();
    by_costs(units, &costs, f)
}

/// As [`longest_first`], each unit borrowed mutably (by the one worker that takes it)
/// and passed with its index.
pub fn longest_first_mut<T, R, C, F>(units: &mut [T], cost: C, f: F) -> Vec<R>
where
    T: Send,
    R: Send,
    C: Fn(&T) -> f64,
    F: Fn(usize, &mut T) -> R + Sync,
{
    let costs: Vec<f64> = units.iter().map(cost).collect();
    // Each lock is taken once, by the worker the unit was handed to.
    let cells: Vec<Mutex<&mut T>> = units.iter_mut().map(Mutex::new).collect();
    let indexed: Vec<(usize, &Mutex<&mut T>)> = cells.iter().enumerate().collect();
    by_costs(&indexed, &costs, |(i, cell)| {
        let mut unit = cell.lock().unwrap_or_else(PoisonError::into_inner);
        f(*i, &mut unit)
    })
}

fn by_costs<T, R, F>(units: &[T], costs: &[f64], f: F) -> Vec<R>
where
    T: Sync,
    R: Send,
    F: Fn(&T) -> R + Sync,
{
    let mut order: Vec<usize> = (0..units.len()).collect();
    order.sort_by(|&a, &b| costs[b].total_cmp(&costs[a]));
    let next = AtomicUsize::new(0);
    let workers = rayon::current_num_threads().clamp(1, units.len().max(1));
    // One task per worker, each taking the next unit in line until none is left (a
    // worker busy elsewhere simply never takes one).
    let mut done: Vec<(usize, R)> = (0..workers)
        .into_par_iter()
        .with_max_len(1)
        .flat_map_iter(|_| {
            let mut mine = Vec::new();
            while let Some(&i) = order.get(next.fetch_add(1, Ordering::Relaxed)) {
                mine.push((i, f(&units[i])));
            }
            mine
        })
        .collect();
    done.sort_by_key(|(i, _)| *i);
    done.into_iter().map(|(_, r)| r).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_unit_once_results_in_input_order_started_longest_first() {
        let units: Vec<u64> = vec![3, 9, 1, 9, 4, 0, 7];
        let started = Mutex::new(Vec::new());
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .expect("pool");
        let out = pool.install(|| {
            longest_first(
                &units,
                |&u| u as f64,
                |&u| {
                    started.lock().expect("lock").push(u);
                    u * u
                },
            )
        });
        assert_eq!(out, vec![9, 81, 1, 81, 16, 0, 49]);
        // One worker: exactly the decreasing order.
        assert_eq!(
            started.into_inner().expect("lock"),
            vec![9, 9, 7, 4, 3, 1, 0]
        );
        // Several workers, more than units, and no units at all.
        for threads in [2, 8] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool");
            let out = pool.install(|| longest_first(&units, |&u| u as f64, |&u| u + 1));
            assert_eq!(out, vec![4, 10, 2, 10, 5, 1, 8]);
            let none: Vec<u64> = pool.install(|| longest_first(&[], |_: &u64| 0.0, |&u| u));
            assert!(none.is_empty());
            // Mutably: each unit updated exactly once, in place.
            let mut counts: Vec<(u64, u32)> = units.iter().map(|&u| (u, 0)).collect();
            let idx = pool.install(|| {
                longest_first_mut(
                    &mut counts,
                    |c| c.0 as f64,
                    |i, c| {
                        c.1 += 1;
                        i
                    },
                )
            });
            assert_eq!(idx, (0..units.len()).collect::<Vec<_>>());
            assert!(counts.iter().all(|c| c.1 == 1));
        }
    }
}
