#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The optimized FPFH (cell-list search, f32 lane kernel, unordered sums) against a direct
//! transcription of the definition (per-query brute-force search, f64 pair features with
//! atan2, Open3D's accumulation order).

use partloc_cloud::fpfh::{FPFH_LEN, pair_feature};
use partloc_cloud::{KdTree, compute_fpfh};
use partloc_core::knn::{BruteForce, NearestNeighbors};
use partloc_core::{Point3f, Vector3f};
use rand::{RngExt, SeedableRng};

fn bin(x: f64) -> usize {
    ((x * 11.0).floor().max(0.0) as usize).min(10)
}

fn reference_fpfh(
    points: &[Point3f],
    normals: &[Vector3f],
    radius: f32,
    max_nn: usize,
) -> (Vec<[f64; FPFH_LEN]>, usize) {
    let bf = BruteForce::new(points);
    let near_edge = std::cell::Cell::new(0usize);
    let mut lists = vec![];
    let mut buf = vec![];
    for p in points {
        bf.hybrid(p, radius, max_nn, &mut buf);
        lists.push(buf.clone());
    }
    let spfh: Vec<[f64; FPFH_LEN]> = (0..points.len())
        .map(|i| {
            let mut h = [0.0; FPFH_LEN];
            let others: Vec<usize> = lists[i]
                .iter()
                .map(|n| n.index)
                .filter(|&k| k != i)
                .collect();
            if others.is_empty() {
                return h;
            }
            let incr = 100.0 / others.len() as f64;
            for k in others {
                let f = pair_feature(&points[i], &normals[i], &points[k], &normals[k])
                    .unwrap_or([0.0; 4]);
                let scaled = [
                    (f[0] + std::f64::consts::PI) / (2.0 * std::f64::consts::PI),
                    (f[1] + 1.0) * 0.5,
                    (f[2] + 1.0) * 0.5,
                ];
                if scaled
                    .iter()
                    .any(|x| ((x * 11.0) - (x * 11.0).round()).abs() < 1e-4)
                {
                    near_edge.set(near_edge.get() + 1);
                }
                h[bin((f[0] + std::f64::consts::PI) / (2.0 * std::f64::consts::PI))] += incr;
                h[11 + bin((f[1] + 1.0) * 0.5)] += incr;
                h[22 + bin((f[2] + 1.0) * 0.5)] += incr;
            }
            h
        })
        .collect();
    let f = (0..points.len())
        .map(|i| {
            let mut f = [0.0; FPFH_LEN];
            let mut sum = [0.0; 3];
            for n in &lists[i] {
                if n.index == i || n.dist2 == 0.0 {
                    continue;
                }
                for j in 0..FPFH_LEN {
                    let v = spfh[n.index][j] / n.dist2 as f64;
                    sum[j / 11] += v;
                    f[j] += v;
                }
            }
            for j in 0..FPFH_LEN {
                let s = if sum[j / 11] != 0.0 {
                    100.0 / sum[j / 11]
                } else {
                    0.0
                };
                f[j] = f[j] * s + spfh[i][j];
            }
            f
        })
        .collect();
    (f, near_edge.get())
}

#[test]
fn optimized_fpfh_matches_the_definition() {
    // A bumpy surface plus a box corner and a few isolated points, random normals noise.
    let mut rng = rand_pcg::Pcg64::seed_from_u64(21);
    let mut points = vec![];
    let mut normals = vec![];
    for _ in 0..1500 {
        let x: f32 = rng.random_range(0.0..0.1);
        let y: f32 = rng.random_range(0.0..0.1);
        let z = 0.01 * (x * 60.0).sin() * (y * 45.0).cos();
        points.push(Point3f::new(x + 0.4, y, z));
        let n = Vector3f::new(
            -0.6 * (x * 60.0).cos() * (y * 45.0).cos(),
            0.45 * (x * 60.0).sin() * (y * 45.0).sin(),
            1.0,
        )
        .normalize();
        normals.push(n);
    }
    for _ in 0..500 {
        let a: f32 = rng.random_range(0.0..0.05);
        let b: f32 = rng.random_range(0.0..0.05);
        if rng.random_range(0..2) == 0 {
            points.push(Point3f::new(0.6, a, b));
            normals.push(Vector3f::x());
        } else {
            points.push(Point3f::new(0.6 - a, 0.0, b));
            normals.push(-Vector3f::y());
        }
    }
    for _ in 0..5 {
        points.push(Point3f::new(
            rng.random_range(1.0..2.0),
            rng.random_range(1.0..2.0),
            1.0,
        ));
        normals.push(Vector3f::z());
    }
    points.push(points[10]); // a duplicate
    normals.push(normals[10]);

    let tree = KdTree::new(&points).unwrap();
    let (radius, max_nn) = (0.012, 40);
    let fast = compute_fpfh(&points, &normals, &tree, radius, max_nn);
    let (reference, near_edge) = reference_fpfh(&points, &normals, radius, max_nn);
    let mut off = 0usize;
    let mut own_flip = 0usize;
    eprintln!("near-edge pair features: {near_edge}");
    for (a, b) in fast.iter().zip(&reference) {
        let diff: f64 = a.iter().zip(b).map(|(x, y)| (*x as f64 - y).abs()).sum();
        let norm: f64 = b.iter().sum::<f64>().max(1e-9);
        // f32 sums: ~1e-6 relative. A pair feature within rounding of a bin edge may land in
        // the neighbouring bin (f32 kernel vs f64 reference): allow that for a few points.
        if diff / norm > 1e-4 {
            off += 1;
        }
        if diff / norm > 5e-3 {
            own_flip += 1;
        }
    }
    // f32 sums agree to ~1e-6 relative. A pair feature within rounding of a bin edge (the f32
    // kernel vs the f64 reference) moves one increment (100 / k) to the next bin: that changes
    // the two end points' descriptors by ~1e-2 relative and their neighbours' by less. Only
    // such pairs may cause differences (the SPFH is counted twice per pair: from each end).
    assert!(
        own_flip <= near_edge,
        "{own_flip} points differ by more than one edge flip explains ({near_edge} near-edge pair features)"
    );
    // Here ~10 pairs are near an edge; each touches at most ~2 (max_nn + 1) descriptors, but
    // a systematic error would touch almost all of them.
    assert!(
        off * 50 <= points.len(),
        "{off} of {} points differ ({near_edge} near-edge pair features)",
        points.len()
    );
    // Isolated points have empty descriptors in both.
    for i in 2000..2005 {
        assert!(fast[i].iter().all(|&x| x == 0.0));
    }
}
