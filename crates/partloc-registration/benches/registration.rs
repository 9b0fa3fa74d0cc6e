//! Registration benchmarks (divan): `cargo bench -p partloc-registration`.
//!
//! Nearest-neighbour queries use the uniform-grid index of the test helpers (exact, like
//! `BruteForce`), so the numbers measure this crate's work plus a fast 3-D index.
#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "../tests/common/mod.rs"]
mod common;

use common::grid::GridIndex;
use common::{Surface, random_transform};
use partloc_core::Isometry3;
use partloc_registration::features::{
    nearest_descriptors_brute_force, nearest_descriptors_kd_tree,
};
use partloc_registration::{
    FeatureMatchConfig, IcpConfig, RansacConfig, icp, match_features, ransac_feature_matching,
};

fn main() {
    divan::main();
}

struct IcpCase {
    source: Surface,
    target: Surface,
    index: GridIndex,
    init: Isometry3,
}

/// 5000 source and 15000 target points of the synthetic part, 0.5 mm noise, initial error
/// 5 deg / 5 mm.
fn icp_case() -> IcpCase {
    let mut rng = common::rng(1);
    let truth = random_transform(&mut rng, 1.0, 0.3);
    let source = common::sample_part(&mut rng, 5000).with_noise(&mut rng, 0.0005);
    let target = common::sample_part(&mut rng, 15000)
        .with_noise(&mut rng, 0.0005)
        .transformed(&truth);
    let index = GridIndex::new(&target.points, 0.004);
    let init = random_transform(&mut rng, 5f64.to_radians(), 0.005) * truth;
    IcpCase {
        source,
        target,
        index,
        init,
    }
}

#[divan::bench(sample_count = 20)]
fn icp_point_to_plane_5k_15k(bencher: divan::Bencher) {
    let c = icp_case();
    let cfg = IcpConfig {
        max_correspondence_distance: 0.02,
        ..IcpConfig::default()
    };
    bencher.bench(|| {
        icp(
            &c.source.points,
            None,
            &c.target.points,
            Some(&c.target.normals),
            &c.index,
            &c.init,
            &cfg,
        )
        .unwrap()
    });
}

#[divan::bench(sample_count = 20)]
fn icp_generalized_5k_15k(bencher: divan::Bencher) {
    let c = icp_case();
    let cfg = IcpConfig {
        method: partloc_registration::IcpMethod::GeneralizedIcp,
        max_correspondence_distance: 0.02,
        ..IcpConfig::default()
    };
    bencher.bench(|| {
        icp(
            &c.source.points,
            Some(&c.source.normals),
            &c.target.points,
            Some(&c.target.normals),
            &c.index,
            &c.init,
            &cfg,
        )
        .unwrap()
    });
}

/// 30 iterations exactly (convergence tests off): the cost per Gauss–Newton iteration.
#[divan::bench(sample_count = 10)]
fn icp_point_to_plane_30_iterations(bencher: divan::Bencher) {
    let c = icp_case();
    let cfg = IcpConfig {
        max_correspondence_distance: 0.02,
        relative_fitness: 0.0,
        relative_rmse: 0.0,
        translation_epsilon: 0.0,
        rotation_epsilon: 0.0,
        ..IcpConfig::default()
    };
    bencher.bench(|| {
        let r = icp(
            &c.source.points,
            None,
            &c.target.points,
            Some(&c.target.normals),
            &c.index,
            &c.init,
            &cfg,
        )
        .unwrap();
        assert_eq!(r.iterations, 30);
        r
    });
}

fn random_features(seed: u64, n: usize) -> Vec<[f32; 33]> {
    use rand::RngExt;
    let mut rng = common::rng(seed);
    (0..n)
        .map(|_| std::array::from_fn(|_| rng.random_range(0.0..1.0)))
        .collect()
}

/// Clustered descriptors, closer to real FPFH than uniform ones: 50 cluster centres, spread
/// 0.05 per component.
fn clustered_features(seed: u64, n: usize) -> Vec<[f32; 33]> {
    use rand::RngExt;
    let mut rng = common::rng(seed);
    let centres = random_features(99, 50);
    (0..n)
        .map(|_| {
            let c = centres[rng.random_range(0..50)];
            std::array::from_fn(|k| c[k] + 0.05 * common::gaussian(&mut rng) as f32)
        })
        .collect()
}

fn feature_sets(kind: &str) -> (Vec<[f32; 33]>, Vec<[f32; 33]>) {
    if kind == "clustered" {
        (clustered_features(2, 5000), clustered_features(3, 10000))
    } else {
        (random_features(2, 5000), random_features(3, 10000))
    }
}

/// Exact nearest descriptor, 5000 queries against 10000 FPFH-sized descriptors: brute force.
#[divan::bench(args = ["uniform", "clustered"], sample_count = 5)]
fn feature_nn_5k_10k_brute_force(bencher: divan::Bencher, kind: &str) {
    let (q, d) = feature_sets(kind);
    bencher.bench(|| nearest_descriptors_brute_force(&q, &d, 1));
}

/// The same through the kd-tree (tree build included).
#[divan::bench(args = ["uniform", "clustered"], sample_count = 5)]
fn feature_nn_5k_10k_kd_tree(bencher: divan::Bencher, kind: &str) {
    let (q, d) = feature_sets(kind);
    bencher.bench(|| nearest_descriptors_kd_tree(&q, &d, 1).unwrap());
}

/// Mutual filter on clustered descriptors: both directions.
#[divan::bench(sample_count = 10)]
fn feature_match_mutual_5k_10k(bencher: divan::Bencher) {
    let (q, d) = feature_sets("clustered");
    let cfg = FeatureMatchConfig {
        top_k: 1,
        mutual_filter: true,
    };
    bencher.bench(|| match_features(&q, &d, &cfg).unwrap());
}

/// RANSAC on 2000 model / ~3000 scene points with the given share of wrong matches.
#[divan::bench(args = [0.8, 0.9, 0.95], sample_count = 10)]
fn ransac_2k_3k(bencher: divan::Bencher, outlier_ratio: f64) {
    let mut rng = common::rng(4);
    let truth = random_transform(&mut rng, 2.5, 0.5);
    let source = common::sample_part(&mut rng, 2000).with_noise(&mut rng, 0.0005);
    let target = common::sample_part(&mut rng, 3500)
        .crop(|p| p.x > -0.03)
        .with_noise(&mut rng, 0.0005)
        .transformed(&truth);
    let index = GridIndex::new(&target.points, 0.005);
    let (fs, ft) = common::synthetic_descriptors(
        &mut rng,
        &source.points,
        &index,
        target.points.len(),
        &truth,
        0.003,
        outlier_ratio,
    );
    let corr = match_features(&fs, &ft, &FeatureMatchConfig::default()).unwrap();
    let cfg = RansacConfig::default();
    bencher.bench(|| {
        ransac_feature_matching(
            &source.points,
            &target.points,
            None,
            None,
            &corr,
            &index,
            &cfg,
        )
        .unwrap()
    });
}
