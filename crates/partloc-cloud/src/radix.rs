//! LSD radix sort of `u64` keys (stable, deterministic, O(n) per 8-bit digit).
//!
//! Used where many small integer keys are sorted (voxel keys, grid cells); passes whose digit
//! is the same for every key are skipped, so only the significant bits cost time.

/// Sorts `keys` ascending; only the low `bits` bits may be set.
pub(crate) fn radix_sort_u64(keys: &mut Vec<u64>, bits: u32) {
    let n = keys.len();
    if n < 256 {
        keys.sort_unstable();
        return;
    }
    let mut tmp = vec![0u64; n];
    let passes = bits.div_ceil(8);
    for pass in 0..passes {
        let shift = pass * 8;
        let mut count = [0usize; 256];
        for &k in keys.iter() {
            count[((k >> shift) & 0xff) as usize] += 1;
        }
        if count.contains(&n) {
            continue; // every key has the same digit here
        }
        let mut pos = [0usize; 256];
        let mut sum = 0usize;
        for d in 0..256 {
            pos[d] = sum;
            sum += count[d];
        }
        for &k in keys.iter() {
            let d = ((k >> shift) & 0xff) as usize;
            tmp[pos[d]] = k;
            pos[d] += 1;
        }
        std::mem::swap(keys, &mut tmp);
    }
}

/// Sorts `keys` stably by their bits `lo..hi` (the bits above `hi` must be zero; the bits
/// below `lo` are carried along in their input order), with as few passes as the digit
/// width allows: `ceil((hi - lo) / 12)` passes of equal digits of at most 12 bits, all
/// histograms counted in one read, and passes whose digit is the same for every key skipped.
pub(crate) fn radix_sort_u64_bits(keys: &mut Vec<u64>, lo: u32, hi: u32) {
    let n = keys.len();
    if hi <= lo || n < 2 {
        return;
    }
    if n < 256 {
        let mask = if hi >= 64 { u64::MAX } else { (1u64 << hi) - 1 };
        keys.sort_by_key(|&k| (k & mask) >> lo); // stable
        return;
    }
    let bits = hi - lo;
    let passes = bits.div_ceil(MAX_DIGIT_BITS);
    let width = bits.div_ceil(passes);
    let buckets = 1usize << width;
    let digit_mask = (buckets - 1) as u64;
    let mut count = vec![0usize; buckets * passes as usize];
    for &k in keys.iter() {
        for pass in 0..passes as usize {
            let d = ((k >> (lo + pass as u32 * width)) & digit_mask) as usize;
            count[pass * buckets + d] += 1;
        }
    }
    let mut tmp = vec![0u64; n];
    for pass in 0..passes as usize {
        let shift = lo + pass as u32 * width;
        let count = &mut count[pass * buckets..(pass + 1) * buckets];
        if count.contains(&n) {
            continue; // every key has the same digit here
        }
        let mut sum = 0usize;
        for c in count.iter_mut() {
            let here = *c;
            *c = sum;
            sum += here;
        }
        for &k in keys.iter() {
            let d = ((k >> shift) & digit_mask) as usize;
            tmp[count[d]] = k;
            count[d] += 1;
        }
        std::mem::swap(keys, &mut tmp);
    }
}

/// Widest digit of [`radix_sort_u64_bits`]: 4096 buckets of counts (32 KiB) stay in the L1
/// cache.
const MAX_DIGIT_BITS: u32 = 12;

/// Number of bits needed to represent `max_value`.
pub(crate) fn bits_for(max_value: u64) -> u32 {
    64 - max_value.leading_zeros()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sorts_like_std() {
        let mut s = 99u64;
        let mut v: Vec<u64> = (0..10_000)
            .map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1);
                (s >> 23) & ((1 << 41) - 1)
            })
            .collect();
        let head: Vec<u64> = v[..100].to_vec();
        v.extend_from_slice(&head);
        let mut expected = v.clone();
        expected.sort_unstable();
        radix_sort_u64(&mut v, 41);
        assert_eq!(v, expected);
        let mut same = vec![7u64; 1000];
        radix_sort_u64(&mut same, 3);
        assert!(same.iter().all(|&x| x == 7));
    }

    #[test]
    fn bit_range_sort_is_stable_and_matches_std() {
        let mut s = 7u64;
        for (n, lo, hi) in [
            (10_000usize, 14u32, 55u32),
            (100, 3, 9),
            (5000, 0, 64),
            (3000, 20, 22),
        ] {
            let v: Vec<u64> = (0..n)
                .map(|i| {
                    s = s.wrapping_mul(6364136223846793005).wrapping_add(1);
                    let mask = if hi >= 64 { u64::MAX } else { (1u64 << hi) - 1 };
                    // Low bits: the input position (unique, ascending), so stability shows.
                    ((s >> 7) & mask & !((1u64 << lo) - 1)) | (i as u64 & ((1u64 << lo) - 1))
                })
                .collect();
            let mut expected = v.clone();
            expected.sort_by_key(|&k| k >> lo); // stable
            let mut got = v.clone();
            radix_sort_u64_bits(&mut got, lo, hi);
            assert_eq!(got, expected, "n {n} bits {lo}..{hi}");
        }
    }
}
