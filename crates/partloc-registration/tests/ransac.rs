#![allow(clippy::unwrap_used, clippy::expect_used)]
//! RANSAC with known truth: synthetic part, arbitrary rotations (up to 180 deg), partial
//! overlap, clutter, and synthetic descriptors with a stated share of wrong matches.
//!
//! Tolerance: RANSAC's refit uses the inlier correspondences, whose partners come from an
//! independent sampling (spacing ~2.5 mm) with sigma = 0.5 mm noise on both sides; their errors
//! out over the ~100-450 inliers (~0.1 mm, ~0.2 deg at 100 inliers over a ~4 cm lever arm), but
//! the 7.5 mm gate also admits wrong matches that happen to land near the surface (1-2 % of them:
//! up to a third of the inliers at 95 % outliers), which pull the refit by up to ~0.6 deg. RANSAC
//! is the coarse stage, so we ask 2 mm and 1 deg, far inside ICP's basin, and check that ICP then
//! reaches its own tolerance.

mod common;

use common::grid::GridIndex;
use common::{Surface, pose_error, random_transform};
use partloc_core::Isometry3;
use partloc_registration::{
    Correspondence, FeatureMatchConfig, IcpConfig, RansacConfig, RansacResult, RegistrationError,
    icp, match_features, ransac_feature_matching, ransac_on_features,
};

const SIGMA: f64 = 0.0005;
const TOL_T: f64 = 2e-3;
const TOL_R: f64 = 0.0175;

struct Scene {
    source: Surface,
    target: Surface,
    target_index: GridIndex,
    source_features: Vec<[f32; 33]>,
    target_features: Vec<[f32; 33]>,
    truth: Isometry3,
}

/// Source: the full model (2000 points). Target: an independent sample of the part seen from
/// one side (points with x > -0.03 in the part frame), moved by `truth`, plus 10 % clutter.
fn scene(seed: u64, angle_deg: f64, outlier_ratio: f64) -> Scene {
    let mut rng = common::rng(seed);
    let truth = random_transform(&mut rng, angle_deg.to_radians(), 0.5);
    let source = common::sample_part(&mut rng, 2000).with_noise(&mut rng, SIGMA);
    let visible = common::sample_part(&mut rng, 3500)
        .crop(|p| p.x > -0.03)
        .with_noise(&mut rng, SIGMA);
    let n = visible.points.len();
    let target = visible
        .with_uniform_outliers(&mut rng, n / 10, 0.03)
        .transformed(&truth);
    let target_index = GridIndex::new(&target.points, 0.005);
    let (source_features, target_features) = common::synthetic_descriptors(
        &mut rng,
        &source.points,
        &target_index,
        target.points.len(),
        &truth,
        0.003,
        outlier_ratio,
    );
    Scene {
        source,
        target,
        target_index,
        source_features,
        target_features,
        truth,
    }
}

fn matches(s: &Scene) -> Vec<Correspondence> {
    match_features(
        &s.source_features,
        &s.target_features,
        &FeatureMatchConfig::default(),
    )
    .unwrap()
}

/// Share of correspondences that are wrong under the truth (residual above 3 mm + noise).
fn outlier_share(s: &Scene, c: &[Correspondence]) -> f64 {
    let wrong = c
        .iter()
        .filter(|c| {
            let q = s.truth * s.source.points[c.source].cast::<f64>();
            (q - s.target.points[c.target].cast::<f64>()).norm() > 0.005
        })
        .count();
    wrong as f64 / c.len() as f64
}

fn run(s: &Scene, c: &[Correspondence], config: &RansacConfig) -> RansacResult {
    ransac_feature_matching(
        &s.source.points,
        &s.target.points,
        Some(&s.source.normals),
        Some(&s.target.normals),
        c,
        &s.target_index,
        config,
    )
    .unwrap()
}

#[test]
fn recovers_large_rotations_at_80_90_95_percent_outliers() {
    for (k, (angle, ratio)) in [(180.0, 0.8), (120.0, 0.9), (170.0, 0.95)]
        .into_iter()
        .enumerate()
    {
        let s = scene(k as u64, angle, ratio);
        let c = matches(&s);
        let share = outlier_share(&s, &c);
        // The correspondence set has (at least) the stated share of wrong matches: all source
        // points of the unseen side are wrong too.
        assert!(share >= ratio - 0.05, "case {k}: {share}");
        let r = run(&s, &c, &RansacConfig::default());
        let (ang, dist) = pose_error(&r.target_from_source, &s.truth);
        eprintln!(
            "case {k}: outliers {share:.3}, {} draws, {} inliers, fitness {:.3}, err {ang:.2e} rad {dist:.2e} m",
            r.iterations, r.num_inliers, r.fitness
        );
        assert!(
            ang < TOL_R && dist < TOL_T,
            "case {k}: {ang} rad, {dist} m, {r:?}"
        );
        // About half of the model is visible.
        assert!(r.fitness > 0.4, "{r:?}");
        assert!(
            r.iterations < RansacConfig::default().max_iterations,
            "{r:?}"
        );
    }
}

#[test]
fn ransac_then_icp_reaches_icp_accuracy() {
    let s = scene(10, 150.0, 0.9);
    let r = run(&s, &matches(&s), &RansacConfig::default());
    let cfg = IcpConfig {
        max_correspondence_distance: 0.005,
        ..IcpConfig::default()
    };
    let fine = icp(
        &s.source.points,
        Some(&s.source.normals),
        &s.target.points,
        Some(&s.target.normals),
        &s.target_index,
        &r.target_from_source,
        &cfg,
    )
    .unwrap();
    let (ang, dist) = pose_error(&fine.target_from_source, &s.truth);
    // Partial overlap (the cut edge pulls a little): 0.6 mm and 0.3 deg.
    assert!(ang < 5.2e-3 && dist < 6e-4, "{ang} rad, {dist} m");
    // Scored with RANSAC's 7.5 mm gate, the refined pose is at least as good.
    let rescored = partloc_registration::evaluate_registration(
        &s.source.points,
        &s.target_index,
        &fine.target_from_source,
        RansacConfig::default().max_correspondence_distance,
    )
    .unwrap();
    assert!(
        rescored.fitness >= r.fitness - 1e-3,
        "{rescored:?} vs {r:?}"
    );
}

#[test]
fn forward_and_inverse_compose_to_identity() {
    let s = scene(20, 100.0, 0.85);
    let c = matches(&s);
    let fwd = run(&s, &c, &RansacConfig::default());
    // Swap roles: the target becomes the source.
    let swapped: Vec<Correspondence> = c
        .iter()
        .map(|c| Correspondence {
            source: c.target,
            target: c.source,
        })
        .collect();
    let source_index = GridIndex::new(&s.source.points, 0.005);
    let bwd = ransac_feature_matching(
        &s.target.points,
        &s.source.points,
        None,
        None,
        &swapped,
        &source_index,
        &RansacConfig::default(),
    )
    .unwrap();
    let (ang, dist) = pose_error(
        &(fwd.target_from_source * bwd.target_from_source),
        &Isometry3::identity(),
    );
    assert!(
        ang < 2.0 * TOL_R && dist < 2.0 * TOL_T,
        "{ang} rad, {dist} m"
    );
}

#[test]
fn from_descriptors_with_mutual_filter_and_normal_check() {
    let s = scene(30, 90.0, 0.9);
    let config = RansacConfig {
        mutual_filter: true,
        normal_angle: Some(30f64.to_radians()),
        ..RansacConfig::default()
    };
    let r = ransac_on_features(
        &s.source.points,
        &s.target.points,
        Some(&s.source.normals),
        Some(&s.target.normals),
        &s.source_features,
        &s.target_features,
        &s.target_index,
        &config,
    )
    .unwrap();
    let (ang, dist) = pose_error(&r.target_from_source, &s.truth);
    assert!(ang < TOL_R && dist < TOL_T, "{ang} rad, {dist} m, {r:?}");
    // The mutual filter removes many wrong matches, so fewer draws are needed than without it.
    let plain = run(&s, &matches(&s), &RansacConfig::default());
    assert!(
        r.iterations <= plain.iterations,
        "{} vs {}",
        r.iterations,
        plain.iterations
    );
    // Missing normals for the normal check is an input error.
    let err = ransac_on_features(
        &s.source.points,
        &s.target.points,
        None,
        Some(&s.target.normals),
        &s.source_features,
        &s.target_features,
        &s.target_index,
        &config,
    );
    assert!(matches!(err, Err(RegistrationError::MissingNormals { .. })));
}

#[test]
fn bit_identical_on_one_and_two_threads_and_seed_dependent() {
    let s = scene(40, 180.0, 0.9);
    let c = matches(&s);
    let (s, c) = (&s, &c);
    let go = |seed| {
        move || {
            run(
                s,
                c,
                &RansacConfig {
                    seed,
                    ..RansacConfig::default()
                },
            )
        }
    };
    let pool = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    };
    let bits = |r: &RansacResult| {
        let mut v: Vec<u64> = r
            .target_from_source
            .to_homogeneous()
            .iter()
            .map(|x| x.to_bits())
            .collect();
        v.extend([
            r.fitness.to_bits(),
            r.inlier_rmse.to_bits(),
            r.num_inliers as u64,
            r.iterations as u64,
        ]);
        v
    };
    let one = pool(1).install(go(7));
    let two = pool(2).install(go(7));
    assert_eq!(bits(&one), bits(&two));
    // Another seed draws other samples (the pose agrees within tolerance, not bit for bit).
    let other = pool(2).install(go(8));
    assert_ne!(bits(&one), bits(&other));
    let (ang, dist) = pose_error(&one.target_from_source, &other.target_from_source);
    assert!(ang < 2.0 * TOL_R && dist < 2.0 * TOL_T);
}

#[test]
fn input_errors_and_hopeless_input() {
    let s = scene(50, 30.0, 0.9);
    let cfg = RansacConfig::default();
    let few = [Correspondence {
        source: 0,
        target: 0,
    }; 2];
    assert!(matches!(
        ransac_feature_matching(
            &s.source.points,
            &s.target.points,
            None,
            None,
            &few,
            &s.target_index,
            &cfg
        ),
        Err(RegistrationError::TooFew { .. })
    ));
    let out_of_range = [Correspondence {
        source: 0,
        target: 10_000_000,
    }; 5];
    assert!(matches!(
        ransac_feature_matching(
            &s.source.points,
            &s.target.points,
            None,
            None,
            &out_of_range,
            &s.target_index,
            &cfg
        ),
        Err(RegistrationError::CorrespondenceOutOfRange { .. })
    ));
    // All correspondences wrong (pure noise): the bound never drops, all draws are used, and
    // whatever wins is supported by a handful of correspondences only. (Its fitness can be
    // sizeable: a wrong pose that lays a box face onto another face overlaps many points.)
    let mut rng = common::rng(51);
    use rand::RngExt;
    let junk: Vec<Correspondence> = (0..500)
        .map(|_| Correspondence {
            source: rng.random_range(0..s.source.points.len()),
            target: rng.random_range(0..s.target.points.len()),
        })
        .collect();
    let r = run(
        &s,
        &junk,
        &RansacConfig {
            max_iterations: 3000,
            ..cfg
        },
    );
    assert_eq!(r.iterations, 3000);
    assert!(r.num_inliers <= 10, "{r:?}");
}
