//! Deterministic parallel reduction.
//!
//! Floating-point addition is not associative, so a rayon `sum()` gives results that depend on
//! how work was split between threads. Here the index range is cut into chunks of a FIXED size
//! (independent of the thread count), each chunk is reduced sequentially in index order, the
//! chunk results are collected in chunk order and folded sequentially. The result is therefore
//! bit-identical on any number of threads.

use rayon::prelude::*;
use std::ops::Range;

/// Number of items per chunk. Large enough to amortise rayon's overhead, small enough to balance
/// a few thousand points over a few threads.
pub(crate) const CHUNK: usize = 512;

/// Maps every chunk `[k*CHUNK, min((k+1)*CHUNK, n))` with `map` in parallel and folds the chunk
/// results in order with `fold`, starting from `init`.
pub(crate) fn chunked_reduce<T, M, F>(n: usize, init: T, map: M, mut fold: F) -> T
where
    T: Send,
    M: Fn(Range<usize>) -> T + Sync,
    F: FnMut(T, T) -> T,
{
    let num_chunks = n.div_ceil(CHUNK);
    let partials: Vec<T> = (0..num_chunks)
        .into_par_iter()
        .map(|k| map(k * CHUNK..((k + 1) * CHUNK).min(n)))
        .collect();
    partials.into_iter().fold(init, &mut fold)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_bits_on_one_and_two_threads() {
        let values: Vec<f64> = (0..10_000)
            .map(|i| ((i as f64) * 0.37).sin() * 1e3)
            .collect();
        let run = || {
            chunked_reduce(
                values.len(),
                0.0f64,
                |r| values[r].iter().sum::<f64>(),
                |a, b| a + b,
            )
        };
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(run);
        let two = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap()
            .install(run);
        assert_eq!(one.to_bits(), two.to_bits());
        // And it is the sum (to rounding).
        let serial: f64 = values.iter().sum();
        assert!((one - serial).abs() < 1e-6);
    }
}
