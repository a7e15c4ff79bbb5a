//! Independent runs, `jobs` at a time: each item taken by the next free worker, its result
//! returned in the items' order (so the first failure reported is the first in the list, not the
//! first a thread met). For a list without dependencies (a study's settings); a campaign's
//! trainings and measurements, which have them, go through [`super::schedule`].
//!
//! Not rayon, though the engine uses it: each item here owns its OS thread from start to end, so
//! the thread's CPU clock measures that item alone (the accuracy study times every run so). A
//! rayon worker may run another item while one waits (`join`, `yield_local`), and the engine's
//! own joins would then steal study items, mixing their CPU times.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Run `work` on every item, `jobs` workers at once; the results in the items' order. A `work`
/// that panics panics the caller once every worker has stopped (as [`std::thread::scope`] does).
pub fn run_each<T: Sync, R: Send>(
    items: &[T],
    jobs: usize,
    work: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, R)>> = Mutex::new(Vec::with_capacity(items.len()));
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, items.len().max(1)) {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::SeqCst);
                let Some(item) = items.get(k) else { return };
                let r = work(item);
                if let Ok(mut all) = results.lock() {
                    all.push((k, r));
                }
            });
        }
    });
    // Reached only when no worker panicked, so no lock was poisoned and every item has a result.
    let mut results = results.into_inner().unwrap_or_else(|e| e.into_inner());
    results.sort_by_key(|(k, _)| *k);
    results.into_iter().map(|(_, r)| r).collect()
}

#[cfg(test)]
mod tests {
    use super::run_each;

    #[test]
    fn every_item_runs_once_and_results_keep_the_items_order() {
        let items: Vec<u64> = (0..57).collect();
        for jobs in [0, 1, 2, 8, 100] {
            let out = run_each(&items, jobs, |&k| {
                // Uneven work, so that the workers finish out of order.
                std::thread::sleep(std::time::Duration::from_micros((k * 7919) % 300));
                k * k
            });
            assert_eq!(out, items.iter().map(|k| k * k).collect::<Vec<_>>());
        }
        assert_eq!(run_each(&[] as &[u64], 4, |&k| k), Vec::<u64>::new());
    }

    #[test]
    fn a_panicking_item_is_reported_not_hidden() {
        let items = [1, 2, 3];
        let out = std::panic::catch_unwind(|| {
            run_each(&items, 2, |&k| {
                assert!(k != 2, "item 2 fails");
                k
            })
        });
        // The panic propagates out of the scope: the caller sees it rather than a short list.
        assert!(out.is_err());
    }
}
