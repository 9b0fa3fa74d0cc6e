//! Fast Point Feature Histograms (R. B. Rusu, N. Blodow, M. Beetz, "Fast Point Feature
//! Histograms (FPFH) for 3D registration", ICRA 2009), with Open3D's `compute_fpfh_feature`
//! semantics.
//!
//! - Neighbourhood: Open3D's hybrid search (at most `max_nn` nearest within `radius`), the
//!   point itself excluded.
//! - Pair feature (Rusu 2009 eq. 1-3, source chosen as in PCL `computePairFeatures`): of the two
//!   points, the *source* is the one whose normal makes the smaller angle with the line joining
//!   them; with `u = n_s`, `v = (p_t - p_s) x u / |.|`, `w = u x v`:
//!   `f1 = atan2(w . n_t, u . n_t)` (in `[-pi, pi]`), `f2 = v . n_t`, `f3 = u . (p_t - p_s) / d`
//!   (both in `[-1, 1]`), `d = |p_t - p_s|`.
//! - SPFH(p): each feature binned into 11 equal bins over its range, each neighbour adding
//!   `100 / k`, so every 11-bin block sums to 100 (Open3D).
//! - FPFH(p) = SPFH(p) + N(sum_k SPFH(p_k) / w_k), with `w_k` the *squared* distance (what both
//!   the Open3D and PCL implementations use; the paper writes the distance) and N normalising
//!   each 11-bin block of the weighted sum to 100. Every block of the result therefore sums to
//!   200 (100 where a point has no neighbour with a non-empty SPFH, 0 without neighbours); this
//!   is exactly Open3D's output. Neighbours at distance 0 (duplicates) are skipped in the
//!   weighted sum, as in Open3D.
//! - Layout: bins 0-10 `f1`, 11-21 `f2`, 22-32 `f3` (Open3D's row order).

use partloc_core::{Point3f, Vector3f};
use rayon::prelude::*;

use crate::batch::{BatchNeighbors, NeighborLists, Search};

/// Bins per angular feature.
pub const FPFH_FEATURE_BINS: usize = 11;
/// Length of an FPFH descriptor.
pub const FPFH_LEN: usize = 3 * FPFH_FEATURE_BINS;
/// An FPFH descriptor.
pub type Fpfh = [f32; FPFH_LEN];

/// Centres per parallel work item.
const FPFH_CHUNK: usize = 256;

/// The pair feature `(f1, f2, f3, d)` of two oriented points (see the module doc), `None` when
/// the points coincide or the line joining them is parallel to the source normal (Open3D and
/// PCL then return all zeros, which FPFH bins as such).
pub fn pair_feature(p1: &Point3f, n1: &Vector3f, p2: &Point3f, n2: &Vector3f) -> Option<[f64; 4]> {
    let mut dp = (p2 - p1).cast::<f64>();
    let d = dp.norm();
    if d == 0.0 {
        return None;
    }
    let n1 = n1.cast::<f64>();
    let n2 = n2.cast::<f64>();
    let a1 = n1.dot(&dp) / d;
    let a2 = n2.dot(&dp) / d;
    // acos(|a1|) > acos(|a2|)  <=>  |a1| < |a2|: p2 is the better source.
    let (u, nt, f3) = if a1.abs() < a2.abs() {
        dp = -dp;
        (n2, n1, -a2)
    } else {
        (n1, n2, a1)
    };
    let v = dp.cross(&u);
    let vn = v.norm();
    if vn == 0.0 {
        return None;
    }
    let v = v / vn;
    let w = u.cross(&v);
    let f2 = v.dot(&nt);
    let f1 = w.dot(&nt).atan2(u.dot(&nt));
    Some([f1, f2, f3, d])
}

#[cfg(test)]
fn bin(x: f64) -> usize {
    // `as usize` saturates negative values to 0; clamp the top (x == range end).
    ((x * FPFH_FEATURE_BINS as f64) as usize).min(FPFH_FEATURE_BINS - 1)
}

/// Cosines of the upper bin edges of `f1`: edge `k` (of 1..=10) lies at
/// `-pi + 2 pi k / 11`; entries are `cos` of edges 6..=10 (in `(0, pi)`), which by symmetry
/// are also the cosines of edges 5..=1 (in `(-pi, 0)`).
const F1_EDGE_COS: [f32; 5] = [
    // cos(pi/11), cos(3pi/11), cos(5pi/11), cos(7pi/11), cos(9pi/11), rounded to f32.
    0.959_493,
    0.654_860_7,
    0.142_314_84,
    -0.415_415,
    -0.841_253_5,
];

/// Neighbours processed together by the pair-feature kernel (one AVX register of `f32`).
const LANES: usize = 8;

/// Histogram bins of the pair features of the centre `(p, n)` with `N` neighbours given as
/// structure-of-arrays lanes: [`pair_feature`] in `f32`, with the arctangent replaced by a
/// sector test and every branch by a select, so that the compiler vectorizes across lanes (the
/// hot loop of FPFH). Only the bins matter, and `f32` rounding moves a value across a bin edge
/// no more often than the `f32` storage of the points already does.
#[inline(always)]
fn pair_bins_lanes<const N: usize>(
    p: [f32; 3],
    n: [f32; 3],
    q: &[[f32; N]; 3],
    m: &[[f32; N]; 3],
) -> [[u32; N]; 3] {
    let mut out = [[0u32; N]; 3];
    let bins = FPFH_FEATURE_BINS as f32;
    let top = (FPFH_FEATURE_BINS - 1) as i32;
    let e = &F1_EDGE_COS;
    for l in 0..N {
        let (mut dx, mut dy, mut dz) = (q[0][l] - p[0], q[1][l] - p[1], q[2][l] - p[2]);
        let d2 = dx * dx + dy * dy + dz * dz;
        // Source choice: compare |n . dp| (the common 1/d does not matter).
        let a1 = n[0] * dx + n[1] * dy + n[2] * dz;
        let a2 = m[0][l] * dx + m[1][l] * dy + m[2][l] * dz;
        let swap = a1.abs() < a2.abs();
        let (ux, uy, uz) = if swap {
            (m[0][l], m[1][l], m[2][l])
        } else {
            (n[0], n[1], n[2])
        };
        let (tx, ty, tz) = if swap {
            (n[0], n[1], n[2])
        } else {
            (m[0][l], m[1][l], m[2][l])
        };
        let sign = if swap { -1.0f32 } else { 1.0 };
        dx *= sign;
        dy *= sign;
        dz *= sign;
        let f3 = (if swap { -a2 } else { a1 }) / d2.sqrt();
        // v = dp x u (unnormalised, length vn), w = u x v (length vn as well).
        let (vx, vy, vz) = (dy * uz - dz * uy, dz * ux - dx * uz, dx * uy - dy * ux);
        let vn = (vx * vx + vy * vy + vz * vz).sqrt();
        let (wx, wy, wz) = (uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx);
        let f2 = (vx * tx + vy * ty + vz * tz) / vn;
        // f1 = atan2(w . nt, u . nt) with both scaled by vn: sector test on c = x / r, which
        // increases the angle as it falls on y >= 0 and as it rises on y < 0.
        let x = (ux * tx + uy * ty + uz * tz) * vn;
        let y = wx * tx + wy * ty + wz * tz;
        let c = x / (x * x + y * y).sqrt();
        let below = (c <= e[0]) as i32
            + (c <= e[1]) as i32
            + (c <= e[2]) as i32
            + (c <= e[3]) as i32
            + (c <= e[4]) as i32;
        let b0 = if y >= 0.0 { 5 + below } else { 5 - below };
        let b1 = (((f2 + 1.0) * 0.5 * bins) as i32).clamp(0, top);
        let b2 = (((f3 + 1.0) * 0.5 * bins) as i32).clamp(0, top);
        // Coincident points or dp parallel to u: Open3D's all-zero feature, bins (5, 5, 5).
        let degenerate = d2 == 0.0 || vn == 0.0;
        out[0][l] = if degenerate { 5 } else { b0 as u32 };
        out[1][l] = if degenerate { 5 } else { b1 as u32 };
        out[2][l] = if degenerate { 5 } else { b2 as u32 };
    }
    out
}

/// Histogram bins (0..11, 11..22, 22..33) of one pair: the one-lane kernel.
#[cfg(test)]
fn pair_bins(p1: &Point3f, n1: &Vector3f, p2: &Point3f, n2: &Vector3f) -> [usize; 3] {
    let b = pair_bins_lanes::<1>(
        [p1.x, p1.y, p1.z],
        [n1.x, n1.y, n1.z],
        &[[p2.x], [p2.y], [p2.z]],
        &[[n2.x], [n2.y], [n2.z]],
    );
    [
        b[0][0] as usize,
        FPFH_FEATURE_BINS + b[1][0] as usize,
        2 * FPFH_FEATURE_BINS + b[2][0] as usize,
    ]
}

/// Simplified point feature histogram of `centre` over its neighbours (`centre` itself, if
/// listed, is skipped).
fn spfh(points: &[Point3f], normals: &[Vector3f], centre: usize, neighbours: &[u32]) -> Fpfh {
    let mut counts = [0u32; FPFH_LEN];
    let (p, n) = (&points[centre], &normals[centre]);
    let (p, n) = ([p.x, p.y, p.z], [n.x, n.y, n.z]);
    let mut q = [[0f32; LANES]; 3];
    let mut m = [[0f32; LANES]; 3];
    let mut filled = 0usize;
    let mut pairs = 0u32;
    let mut flush = |q: &[[f32; LANES]; 3], m: &[[f32; LANES]; 3], used: usize| {
        let b = pair_bins_lanes::<LANES>(p, n, q, m);
        for l in 0..used {
            counts[b[0][l] as usize] += 1;
            counts[FPFH_FEATURE_BINS + b[1][l] as usize] += 1;
            counts[2 * FPFH_FEATURE_BINS + b[2][l] as usize] += 1;
        }
    };
    for &k in neighbours {
        let k = k as usize;
        if k == centre {
            continue;
        }
        pairs += 1;
        let (pk, nk) = (&points[k], &normals[k]);
        for a in 0..3 {
            q[a][filled] = pk[a];
            m[a][filled] = nk[a];
        }
        filled += 1;
        if filled == LANES {
            flush(&q, &m, LANES);
            filled = 0;
        }
    }
    if filled > 0 {
        flush(&q, &m, filled);
    }
    if pairs == 0 {
        return [0.0; FPFH_LEN];
    }
    let incr = 100.0 / pairs as f32;
    counts.map(|c| c as f32 * incr)
}

/// FPFH descriptors of every point (see the module doc for the exact semantics).
///
/// `index` must be built from `points` (a [`crate::KdTree`] answers the neighbourhoods with
/// its batched cell list); `normals` must have one (unit) normal per point. Non-finite points
/// get all-zero descriptors. Deterministic (bit-identical on any thread count), parallel. Each
/// point's neighbourhood is searched once and shared by its SPFH and FPFH stages. The f32
/// pair-feature kernel can put a pair whose feature lies within rounding of a bin edge into
/// the neighbouring bin compared with Open3D's f64 code (about 1 pair in 10^5 here).
pub fn compute_fpfh(
    points: &[Point3f],
    normals: &[Vector3f],
    index: &impl BatchNeighbors,
    radius: f32,
    max_nn: usize,
) -> Vec<Fpfh> {
    let all: Vec<usize> = (0..points.len()).collect();
    compute_fpfh_for(points, normals, index, radius, max_nn, &all)
}

/// FPFH descriptors of the points `queries` (in that order), with neighbourhoods taken from
/// the full cloud `points` (so the result equals `compute_fpfh(..)[q]` for each `q`). Only the
/// SPFHs of the queries and their neighbours are computed.
///
/// Indices out of range get all-zero descriptors, as do non-finite points; a length mismatch
/// between `points`, `normals` and `index` gives all-zero descriptors for every query.
pub fn compute_fpfh_for(
    points: &[Point3f],
    normals: &[Vector3f],
    index: &impl BatchNeighbors,
    radius: f32,
    max_nn: usize,
    queries: &[usize],
) -> Vec<Fpfh> {
    let n = points.len();
    if normals.len() != n || index.len() != n {
        return vec![[0.0; FPFH_LEN]; queries.len()];
    }
    // Slots: the distinct centres whose SPFH is needed (queries first, then their
    // neighbours), in a deterministic order.
    let mut slot_of = vec![u32::MAX; n];
    let mut centres: Vec<usize> = Vec::with_capacity(queries.len());
    for &q in queries {
        if q < n && slot_of[q] == u32::MAX {
            slot_of[q] = centres.len() as u32;
            centres.push(q);
        }
    }
    // Open3D's hybrid search counts the point itself among max_nn; so does ours.
    let search = Search::Hybrid { radius, max_nn };
    let gather = |c: &[usize]| -> Vec<Point3f> { c.iter().map(|&i| points[i]).collect() };
    let query_lists = index.neighbor_sets(&gather(&centres), search);
    let n_query_centres = centres.len();
    // With every point a query (compute_fpfh) all neighbours are centres already.
    let scan = if n_query_centres == n {
        0
    } else {
        n_query_centres
    };
    for q in 0..scan {
        for &k in query_lists.get(q).0 {
            let k = k as usize;
            if slot_of[k] == u32::MAX {
                slot_of[k] = centres.len() as u32;
                centres.push(k);
            }
        }
    }
    let extra_lists: NeighborLists = if centres.len() > n_query_centres {
        index.neighbor_sets(&gather(&centres[n_query_centres..]), search)
    } else {
        NeighborLists::default()
    };
    let lists_of = |slot: usize| -> &[u32] {
        if slot < n_query_centres {
            query_lists.get(slot).0
        } else {
            extra_lists.get(slot - n_query_centres).0
        }
    };
    let spfhs: Vec<Fpfh> = (0..centres.len())
        .into_par_iter()
        .with_min_len(FPFH_CHUNK)
        .map(|s| spfh(points, normals, centres[s], lists_of(s)))
        .collect();

    queries
        .par_iter()
        .with_min_len(FPFH_CHUNK)
        .map(|&q| {
            if q >= n {
                return [0.0; FPFH_LEN];
            }
            let slot = slot_of[q] as usize;
            let (nbrs, d2) = query_lists.get(slot);
            let mut acc = [0f32; FPFH_LEN];
            for (&k, &d) in nbrs.iter().zip(d2) {
                // Skips the point itself and duplicates (Open3D skips zero distances).
                if d == 0.0 {
                    continue;
                }
                let w = 1.0 / d;
                let h = &spfhs[slot_of[k as usize] as usize];
                for j in 0..FPFH_LEN {
                    acc[j] += h[j] * w;
                }
            }
            let own = &spfhs[slot];
            let mut out = [0f32; FPFH_LEN];
            for b in 0..3 {
                let block = b * FPFH_FEATURE_BINS..(b + 1) * FPFH_FEATURE_BINS;
                let sum: f32 = acc[block.clone()].iter().sum();
                let scale = if sum != 0.0 { 100.0 / sum } else { 0.0 };
                for j in block {
                    out[j] = acc[j] * scale + own[j];
                }
            }
            out
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::KdTree;
    use crate::normals::{NormalSearch, estimate_normals};
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};
    use partloc_core::PointCloud;
    use partloc_core::knn::BruteForce;

    #[test]
    fn pair_feature_hand_computed() {
        // n1 = z, n2 tilted by 60 deg towards +x, p2 = p1 + x. |a1| = 0 < |a2| = sin 60, so
        // p2 is the source: u = n2, dp = -x, v = dp x u = (0, cos 60, 0)/|.| = y,
        // w = u x v = (-cos 60, 0, sin 60); f1 = atan2(w.n1, u.n1) = 60 deg, f2 = v.n1 = 0,
        // f3 = -sin 60.
        let a = 60f64.to_radians();
        let p1 = Point3f::origin();
        let p2 = Point3f::new(1.0, 0.0, 0.0);
        let n1 = Vector3f::z();
        let n2 = Vector3f::new(a.sin() as f32, 0.0, a.cos() as f32);
        let [f1, f2, f3, d] = pair_feature(&p1, &n1, &p2, &n2).unwrap();
        assert!((f1 - a).abs() < 1e-6, "{f1}");
        assert!(f2.abs() < 1e-7);
        assert!((f3 + a.sin()).abs() < 1e-7);
        assert_eq!(d, 1.0);
        // Symmetric: swapping the points gives the same feature.
        let g = pair_feature(&p2, &n2, &p1, &n1).unwrap();
        assert!((g[0] - f1).abs() < 1e-12 && (g[1] - f2).abs() < 1e-12);
        assert!((g[2] - f3).abs() < 1e-12);
        assert!(pair_feature(&p1, &n1, &p1, &n1).is_none());
    }

    #[test]
    fn edge_cosines_and_sector_bins_match_atan2() {
        for (i, &c) in F1_EDGE_COS.iter().enumerate() {
            let k = 6 + i as i32;
            let angle = std::f64::consts::PI * (2 * k - 11) as f64 / 11.0;
            assert!((c as f64 - angle.cos()).abs() < 1e-7);
        }
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(8);
        let mut checked = 0;
        for _ in 0..100_000 {
            let unit = |rng: &mut rand_pcg::Pcg64| {
                Vector3f::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                )
                .normalize()
            };
            let p1 = Point3f::new(rng.random_range(-0.01..0.01), 0.0, 0.0);
            let p2 = Point3f::new(0.0, rng.random_range(-0.01..0.01), 0.005);
            let (n1, n2) = (unit(&mut rng), unit(&mut rng));
            let Some(ft) = pair_feature(&p1, &n1, &p2, &n2) else {
                continue;
            };
            let exact = [
                (ft[0] + std::f64::consts::PI) / (2.0 * std::f64::consts::PI),
                (ft[1] + 1.0) * 0.5,
                (ft[2] + 1.0) * 0.5,
            ];
            // Skip values within rounding distance of an edge.
            if exact.iter().any(|x| {
                let s = x * 11.0;
                (s - s.round()).abs() < 1e-4
            }) {
                continue;
            }
            let expected = [bin(exact[0]), 11 + bin(exact[1]), 22 + bin(exact[2])];
            assert_eq!(pair_bins(&p1, &n1, &p2, &n2), expected, "{ft:?}");
            checked += 1;
        }
        assert!(checked > 99_000);
    }

    #[test]
    fn lane_kernel_equals_one_lane() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let pts: Vec<Point3f> = (0..23)
            .map(|_| {
                Point3f::new(
                    rng.random_range(-0.01..0.01),
                    rng.random_range(-0.01..0.01),
                    rng.random_range(-0.01..0.01),
                )
            })
            .collect();
        let mut ns: Vec<Vector3f> = (0..23)
            .map(|_| {
                Vector3f::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                )
                .normalize()
            })
            .collect();
        ns[5] = ns[0]; // a parallel pair
        let mut pts = pts;
        pts[7] = pts[0]; // a duplicate
        let nbrs: Vec<u32> = (0..23).collect(); // includes the centre itself
        let h = spfh(&pts, &ns, 0, &nbrs);
        let mut counts = [0u32; FPFH_LEN];
        for k in 1..23 {
            for b in pair_bins(&pts[0], &ns[0], &pts[k], &ns[k]) {
                counts[b] += 1;
            }
        }
        let expected = counts.map(|c| c as f32 * (100.0 / 22.0));
        assert_eq!(h, expected);
    }

    #[test]
    fn fpfh_hand_computed_three_points() {
        // p0 at the origin (n = z), p1 = (1, 0, 0) with n tilted 60 deg (feature above: bins
        // f1 -> floor(11 (pi/3 + pi) / 2pi) = 7, f2 -> 5, f3 -> floor(11 (1 - sin 60)/2) = 0),
        // p2 = (0, 2, 0) with n = z: (p0, p2) coplanar normals -> f1 = 0 (bin 5), f2 = 0 (5),
        // f3 = 0 (5). (p1, p2): computed by pair_feature.
        let a = 60f64.to_radians();
        let pts = vec![
            Point3f::origin(),
            Point3f::new(1.0, 0.0, 0.0),
            Point3f::new(0.0, 2.0, 0.0),
        ];
        let ns = vec![
            Vector3f::z(),
            Vector3f::new(a.sin() as f32, 0.0, a.cos() as f32),
            Vector3f::z(),
        ];
        let bf = BruteForce::new(&pts);
        let f = compute_fpfh(&pts, &ns, &bf, 10.0, 10);
        let b = |x: f64| bin(x);
        let feat = |i: usize, j: usize| pair_feature(&pts[i], &ns[i], &pts[j], &ns[j]).unwrap();
        let bins_of = |ft: [f64; 4]| {
            [
                b((ft[0] + std::f64::consts::PI) / (2.0 * std::f64::consts::PI)),
                11 + b((ft[1] + 1.0) * 0.5),
                22 + b((ft[2] + 1.0) * 0.5),
            ]
        };
        assert_eq!(bins_of(feat(0, 1)), [7, 16, 22]);
        assert_eq!(bins_of(feat(0, 2)), [5, 16, 27]);
        // SPFH by hand: each point has 2 neighbours, +50 per pair and feature.
        let mut spfh = [[0f32; 33]; 3];
        for (i, j) in [(0, 1), (0, 2), (1, 2)] {
            for bi in bins_of(feat(i, j)) {
                spfh[i][bi] += 50.0;
                spfh[j][bi] += 50.0;
            }
        }
        // FPFH(0) = SPFH(0) + normalise(SPFH(1)/1 + SPFH(2)/4) per block.
        for i in 0..3 {
            let others: Vec<usize> = (0..3).filter(|&j| j != i).collect();
            let mut acc = [0f64; 33];
            for &j in &others {
                let w = 1.0 / (pts[i] - pts[j]).norm_squared() as f64;
                for k in 0..33 {
                    acc[k] += spfh[j][k] as f64 * w;
                }
            }
            for blk in 0..3 {
                let s: f64 = acc[blk * 11..blk * 11 + 11].iter().sum();
                for k in blk * 11..blk * 11 + 11 {
                    let expected = (acc[k] * 100.0 / s) as f32 + spfh[i][k];
                    assert!((f[i][k] - expected).abs() < 1e-4, "point {i} bin {k}");
                }
                let total: f32 = f[i][blk * 11..blk * 11 + 11].iter().sum();
                assert!((total - 200.0).abs() < 1e-3);
            }
        }
        // Explicit values for point 0: its SPFH has f1 bins 7 and 5 at 50 each.
        assert_eq!(spfh[0][7], 50.0);
        assert_eq!(spfh[0][5], 50.0);
    }

    /// A curved, non-symmetric test surface with normals estimated by PCA.
    fn surface() -> PointCloud {
        let mut pts = vec![];
        for i in 0..24 {
            for j in 0..24 {
                let x = i as f32 * 0.004 + 0.0007 * ((j * 7 % 5) as f32);
                let y = j as f32 * 0.004;
                let z = 0.02 * (x * 30.0).sin() * (y * 20.0).cos() + 0.3 * x * y;
                pts.push(Point3f::new(x + 0.3, y - 0.1, z + 0.05));
            }
        }
        PointCloud::from_points(pts)
    }

    #[test]
    fn invariant_under_rigid_transform() {
        let cloud = surface();
        let tree = KdTree::new(&cloud.points).unwrap();
        let search = NormalSearch::Knn(12);
        let normals = estimate_normals(&cloud, &tree, search);
        // The radius avoids lattice distances (20 mm = 5 spacings): a point exactly on the
        // sphere would enter or leave a neighbourhood by rounding, which is not a bug.
        let f = compute_fpfh(&cloud.points, &normals, &tree, 0.0185, 100);

        let t = Isometry3::from_parts(
            Translation3::new(0.2, -0.4, 0.7),
            UnitQuaternion::from_euler_angles(0.7, -0.4, 2.1),
        );
        let moved = cloud.transformed(&t);
        // Rotated normals (re-estimating them would add the solver's rounding, not test FPFH).
        let moved_normals: Vec<Vector3f> = normals
            .iter()
            .map(|n| (t.rotation * n.cast::<f64>()).cast::<f32>())
            .collect();
        let tree2 = KdTree::new(&moved.points).unwrap();
        let g = compute_fpfh(&moved.points, &moved_normals, &tree2, 0.0185, 100);
        let mut worst = 0.0f32;
        for (a, b) in f.iter().zip(&g) {
            let diff: f32 = a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum();
            let norm: f32 = a.iter().sum();
            worst = worst.max(diff / norm);
        }
        assert!(worst < 1e-3, "worst relative L1 difference {worst}");
    }

    #[test]
    fn deterministic_and_subset_equals_full() {
        let cloud = surface();
        let tree = KdTree::new(&cloud.points).unwrap();
        let normals = estimate_normals(&cloud, &tree, NormalSearch::Knn(12));
        let f = compute_fpfh(&cloud.points, &normals, &tree, 0.015, 40);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let f1 = one.install(|| compute_fpfh(&cloud.points, &normals, &tree, 0.015, 40));
        assert_eq!(f, f1);
        let q = vec![100, 5, 300, 5, 575, 10_000];
        let s = compute_fpfh_for(&cloud.points, &normals, &tree, 0.015, 40, &q);
        assert_eq!(s[0], f[100]);
        assert_eq!(s[1], f[5]);
        assert_eq!(s[2], f[300]);
        assert_eq!(s[3], f[5]);
        assert_eq!(s[4], f[575]);
        assert_eq!(s[5], [0.0; FPFH_LEN]);
        // Distinctive: a corner and an interior point differ.
        let d: f32 = f[0].iter().zip(&f[300]).map(|(a, b)| (a - b).abs()).sum();
        assert!(d > 10.0);
    }
}
