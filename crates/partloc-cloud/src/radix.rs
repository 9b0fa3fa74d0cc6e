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
}
