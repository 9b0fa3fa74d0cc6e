//! Surface samples of a mesh drawn exactly as the reference evaluator draws them.
//!
//! `bop_eval.py` evaluates its metrics on `N` points sampled uniformly on the model surface with
//! NumPy's `default_rng(seed)` (PCG64 seeded through `SeedSequence`): triangles chosen with
//! probability proportional to their area (`Generator.choice(p=...)`: inverse CDF by binary
//! search), then barycentric `u, v` uniform with the fold `u + v > 1 -> (1 - u, 1 - v)`.
//! Reproducing the generator bit for bit makes the two evaluators use the same points, so their
//! numbers agree to rounding instead of to sampling noise.
//!
//! The generator: NumPy's `SeedSequence` hashes the seed into a 128-bit pool (O'Neill's
//! `seed_seq` design, the constants below are NumPy's), expands it into four 64-bit words, and
//! PCG64 (128-bit LCG, XSL-RR output; O'Neill 2014) is seeded with state = words 0,1 and
//! stream = words 2,3 (high word first). `rand_pcg::Pcg64::new(state, stream)` follows the same
//! PCG reference initialisation and outputs after stepping, like NumPy. Doubles are
//! `(next_u64 >> 11) * 2^-53`.

use nalgebra::Point3;
use rand::Rng;
use rand_pcg::Pcg64;

const INIT_A: u32 = 0x43b0_d7e5;
const MULT_A: u32 = 0x931e_8875;
const INIT_B: u32 = 0x8b51_f9dd;
const MULT_B: u32 = 0x58f3_8ded;
const MIX_MULT_L: u32 = 0xca01_f9dd;
const MIX_MULT_R: u32 = 0x4973_f715;
const XSHIFT: u32 = 16;
const POOL_SIZE: usize = 4;

fn hashmix(value: u32, hash_const: &mut u32) -> u32 {
    let mut v = value ^ *hash_const;
    *hash_const = hash_const.wrapping_mul(MULT_A);
    v = v.wrapping_mul(*hash_const);
    v ^ (v >> XSHIFT)
}

fn mix(x: u32, y: u32) -> u32 {
    let r = MIX_MULT_L
        .wrapping_mul(x)
        .wrapping_sub(MIX_MULT_R.wrapping_mul(y));
    r ^ (r >> XSHIFT)
}

/// The entropy pool of `numpy.random.SeedSequence(seed)`.
fn seed_sequence_pool(seed: u64) -> [u32; POOL_SIZE] {
    // An integer seed becomes its 32-bit words, least significant first (0 -> [0]).
    let mut entropy = vec![seed as u32];
    if seed >> 32 != 0 {
        entropy.push((seed >> 32) as u32);
    }
    let mut pool = [0u32; POOL_SIZE];
    let mut hc = INIT_A;
    for (i, p) in pool.iter_mut().enumerate() {
        *p = hashmix(entropy.get(i).copied().unwrap_or(0), &mut hc);
    }
    for src in 0..POOL_SIZE {
        for dst in 0..POOL_SIZE {
            if src != dst {
                let h = hashmix(pool[src], &mut hc);
                pool[dst] = mix(pool[dst], h);
            }
        }
    }
    for &e in entropy.iter().skip(POOL_SIZE) {
        for p in pool.iter_mut() {
            let h = hashmix(e, &mut hc);
            *p = mix(*p, h);
        }
    }
    pool
}

/// `SeedSequence(seed).generate_state(4, np.uint64)`.
fn seed_sequence_state64(seed: u64) -> [u64; 4] {
    let pool = seed_sequence_pool(seed);
    let mut hc = INIT_B;
    let mut words = [0u32; 8];
    for (i, w) in words.iter_mut().enumerate() {
        let mut v = pool[i % POOL_SIZE] ^ hc;
        hc = hc.wrapping_mul(MULT_B);
        v = v.wrapping_mul(hc);
        *w = v ^ (v >> XSHIFT);
    }
    let mut out = [0u64; 4];
    for k in 0..4 {
        out[k] = words[2 * k] as u64 | ((words[2 * k + 1] as u64) << 32);
    }
    out
}

/// NumPy's `default_rng(seed)`: a PCG64 stream and its `random()` doubles.
#[derive(Debug, Clone)]
pub struct NumpyRng {
    pcg: Pcg64,
}

impl NumpyRng {
    /// `numpy.random.default_rng(seed)`.
    pub fn new(seed: u64) -> Self {
        let s = seed_sequence_state64(seed);
        let state = ((s[0] as u128) << 64) | s[1] as u128;
        let stream = ((s[2] as u128) << 64) | s[3] as u128;
        NumpyRng {
            pcg: Pcg64::new(state, stream),
        }
    }

    /// `Generator.random()`: uniform in `[0, 1)` with 53 random bits.
    pub fn random(&mut self) -> f64 {
        (self.pcg.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }
}

/// NumPy's pairwise summation of a contiguous `float64` array (`np.sum`), so that the triangle
/// probabilities, and hence the chosen triangles, are bit-identical.
pub fn numpy_sum(a: &[f64]) -> f64 {
    const BLOCK: usize = 128;
    let n = a.len();
    if n < 8 {
        let mut r = 0.0;
        for &x in a {
            r += x;
        }
        r
    } else if n <= BLOCK {
        let mut r = [0.0f64; 8];
        r.copy_from_slice(&a[..8]);
        let mut i = 8;
        while i < n - n % 8 {
            for j in 0..8 {
                r[j] += a[i + j];
            }
            i += 8;
        }
        let mut res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        while i < n {
            res += a[i];
            i += 1;
        }
        res
    } else {
        let mut n2 = n / 2;
        n2 -= n2 % 8;
        numpy_sum(&a[..n2]) + numpy_sum(&a[n2..])
    }
}

/// `sample_mesh(v, t, n, seed)` of `bop_eval.py`: `n` points on the surface of the triangles
/// `triangles` over `vertices`, in the units of `vertices`. Returns an empty list when the mesh
/// has no area.
pub fn sample_surface(
    vertices: &[Point3<f64>],
    triangles: &[[u32; 3]],
    n: usize,
    seed: u64,
) -> Vec<Point3<f64>> {
    let tri: Vec<[Point3<f64>; 3]> = triangles
        .iter()
        .map(|t| {
            [
                vertices[t[0] as usize],
                vertices[t[1] as usize],
                vertices[t[2] as usize],
            ]
        })
        .collect();
    let area: Vec<f64> = tri
        .iter()
        .map(|[a, b, c]| {
            let (e1, e2) = (b - a, c - a);
            // np.cross component formulas, then the norm as a sequential sum of squares.
            let cx = e1.y * e2.z - e1.z * e2.y;
            let cy = e1.z * e2.x - e1.x * e2.z;
            let cz = e1.x * e2.y - e1.y * e2.x;
            0.5 * (cx * cx + cy * cy + cz * cz).sqrt()
        })
        .collect();
    let total = numpy_sum(&area);
    if tri.is_empty() || !(total > 0.0 && total.is_finite()) {
        return Vec::new();
    }
    let mut cdf = Vec::with_capacity(area.len());
    let mut acc = 0.0;
    for a in &area {
        acc += a / total;
        cdf.push(acc);
    }
    let last = acc;
    for c in &mut cdf {
        *c /= last;
    }
    let mut rng = NumpyRng::new(seed);
    // choice(): searchsorted(side='right') = the first index whose cdf exceeds u.
    let idx: Vec<usize> = (0..n)
        .map(|_| {
            let u = rng.random();
            cdf.partition_point(|&c| c <= u).min(tri.len() - 1)
        })
        .collect();
    let mut out = Vec::with_capacity(n);
    for &i in &idx {
        let (mut u, mut v) = (rng.random(), rng.random());
        if u + v > 1.0 {
            u = 1.0 - u;
            v = 1.0 - v;
        }
        let [a, b, c] = tri[i];
        let p = |k: usize| a[k] + u * (b[k] - a[k]) + v * (c[k] - a[k]);
        out.push(Point3::new(p(0), p(1), p(2)));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_rng_zero_matches_numpy() {
        // python -c "import numpy as np; r = np.random.default_rng(0); print(repr(r.random(3)))"
        // -> [0.6369616873214543, 0.2697867137638703, 0.04097352393619469]
        let mut r = NumpyRng::new(0);
        assert_eq!(r.random(), 0.6369616873214543);
        assert_eq!(r.random(), 0.2697867137638703);
        assert_eq!(r.random(), 0.04097352393619469);
    }

    #[test]
    fn pairwise_sum_is_close_to_plain_sum() {
        let v: Vec<f64> = (0..1000).map(|i| (i as f64 * 0.37).sin()).collect();
        let plain: f64 = v.iter().sum();
        assert!((numpy_sum(&v) - plain).abs() < 1e-12);
        assert_eq!(numpy_sum(&[1.0, 2.0, 3.0]), 6.0);
    }

    #[test]
    fn samples_lie_on_the_triangles() {
        let v = vec![
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
            Point3::new(0.0, 0.0, 3.0),
        ];
        let pts = sample_surface(&v, &[[0, 1, 2], [0, 1, 3]], 500, 1);
        assert_eq!(pts.len(), 500);
        // Triangle 2 (in the xz plane) has 3x the area: about 3/4 of the samples.
        let in_xz = pts.iter().filter(|p| p.y == 0.0 && p.z > 0.0).count();
        assert!((300..450).contains(&in_xz), "{in_xz}");
        for p in &pts {
            assert!(p.x >= 0.0 && p.y >= 0.0 && p.z >= 0.0);
            assert!(p.z == 0.0 || p.y == 0.0);
            assert!(p.x + p.y <= 1.0 + 1e-12 && p.x + p.z / 3.0 <= 1.0 + 1e-12);
        }
    }
}
