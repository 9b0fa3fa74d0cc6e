#![allow(clippy::unwrap_used, clippy::expect_used)]
//! ICP with known truth on a synthetic part.
//!
//! Source and target are INDEPENDENT samples of the same surface (so no point has an exact
//! partner), each with Gaussian noise of sigma = 0.5 mm. With n ~ 3000 correspondences and a
//! part of ~0.1 m, the statistical error of the pose is ~sigma / sqrt(n) ~ 0.01 mm in translation
//! and ~0.01 mm / 0.05 m ~ 2e-4 rad in rotation; the sampling of the surface adds a comparable
//! bias for point-to-point. Tolerances are 0.3 mm and 0.15 deg (2.6e-3 rad): one order of
//! magnitude above those, two below the initial error.

mod common;

use common::grid::GridIndex;
use common::{Surface, pose_error, random_transform};
use partloc_core::Isometry3;
use partloc_core::knn::NearestNeighbors;
use partloc_registration::{
    IcpConfig, IcpMethod, IcpResult, NormalField, RegistrationError, RobustKernel,
    evaluate_registration, icp, icp_with_normal_field,
};

const SIGMA: f64 = 0.0005;
const TOL_T: f64 = 3e-4;
const TOL_R: f64 = 2.6e-3;

struct Case {
    source: Surface,
    target: Surface,
    target_index: GridIndex,
    truth: Isometry3,
}

/// Source: 3000 points in the part frame. Target: 5000 points of the part moved by `truth`.
fn case(seed: u64, angle_deg: f64, distance: f64) -> Case {
    let mut rng = common::rng(seed);
    let truth = random_transform(&mut rng, angle_deg.to_radians(), distance);
    let source = common::sample_part(&mut rng, 3000).with_noise(&mut rng, SIGMA);
    let target = common::sample_part(&mut rng, 5000)
        .with_noise(&mut rng, SIGMA)
        .transformed(&truth);
    let target_index = GridIndex::new(&target.points, 0.005);
    Case {
        source,
        target,
        target_index,
        truth,
    }
}

fn run(c: &Case, initial: &Isometry3, config: &IcpConfig) -> IcpResult {
    icp(
        &c.source.points,
        Some(&c.source.normals),
        &c.target.points,
        Some(&c.target.normals),
        &c.target_index,
        initial,
        config,
    )
    .unwrap()
}

/// A perturbed initial guess: truth composed with a random offset of the given size.
fn perturbed(c: &Case, seed: u64, angle_deg: f64, distance: f64) -> Isometry3 {
    let mut rng = common::rng(seed);
    random_transform(&mut rng, angle_deg.to_radians(), distance) * c.truth
}

fn coarse(method: IcpMethod) -> IcpConfig {
    IcpConfig {
        method,
        // Must exceed the initial misalignment: 15 deg over a 0.07 m lever arm + 2 cm.
        max_correspondence_distance: 0.04,
        max_iterations: 100,
        ..IcpConfig::default()
    }
}

/// Coarse-to-fine schedule: a wide gate to pull in, then a tight one to drop false pairs.
fn coarse_to_fine(c: &Case, initial: &Isometry3, method: IcpMethod) -> IcpResult {
    let first = run(c, initial, &coarse(method));
    let fine = IcpConfig {
        max_correspondence_distance: 0.005,
        ..coarse(method)
    };
    run(c, &first.target_from_source, &fine)
}

#[test]
fn point_to_plane_recovers_15_degrees_2_cm() {
    for seed in 0..3 {
        let c = case(seed, 30.0, 0.1);
        let init = perturbed(&c, 100 + seed, 15.0, 0.02);
        let r = coarse_to_fine(&c, &init, IcpMethod::PointToPlane);
        let (ang, dist) = pose_error(&r.target_from_source, &c.truth);
        assert!(r.converged, "seed {seed}: {r:?}");
        assert!(
            ang < TOL_R && dist < TOL_T,
            "seed {seed}: {ang} rad, {dist} m"
        );
        // All source points overlap the target: fitness ~ 1, rmse ~ noise (two noisy samples
        // and the sampling gap: a few sigma).
        assert!(r.fitness > 0.98, "{r:?}");
        assert!(
            r.inlier_rmse < 6.0 * SIGMA && r.inlier_rmse > SIGMA,
            "{r:?}"
        );
        // The PointCloud wrapper is the same call.
        let via_clouds = {
            let mut src = partloc_core::PointCloud::from_points(c.source.points.clone());
            src.normals = Some(c.source.normals.clone());
            let mut tgt = partloc_core::PointCloud::from_points(c.target.points.clone());
            tgt.normals = Some(c.target.normals.clone());
            partloc_registration::icp_clouds(
                &src,
                &tgt,
                &c.target_index,
                &init,
                &coarse(IcpMethod::PointToPlane),
            )
            .unwrap()
        };
        assert_eq!(via_clouds, run(&c, &init, &coarse(IcpMethod::PointToPlane)));
        // The reported score is the score of the returned pose.
        let s = evaluate_registration(
            &c.source.points,
            &c.target_index,
            &r.target_from_source,
            0.005,
        )
        .unwrap();
        assert_eq!(s, r.score());
    }
}

#[test]
fn point_to_source_plane_recovers_15_degrees_2_cm_forward_and_inverse() {
    for seed in 0..3 {
        let c = case(50 + seed, 30.0, 0.1);
        let init = perturbed(&c, 500 + seed, 15.0, 0.02);
        let r = coarse_to_fine(&c, &init, IcpMethod::PointToSourcePlane);
        let (ang, dist) = pose_error(&r.target_from_source, &c.truth);
        assert!(r.converged, "seed {seed}: {r:?}");
        assert!(
            ang < TOL_R && dist < TOL_T,
            "seed {seed}: {ang} rad, {dist} m"
        );
        assert!(r.fitness > 0.98, "{r:?}");
        // The other way round (the target's normals now serve as the source's).
        let back = Case {
            source: c.target.clone(),
            target: c.source.clone(),
            target_index: GridIndex::new(&c.source.points, 0.005),
            truth: c.truth.inverse(),
        };
        let init_back = perturbed(&back, 600 + seed, 15.0, 0.02);
        let rb = coarse_to_fine(&back, &init_back, IcpMethod::PointToSourcePlane);
        let (ang, dist) = pose_error(
            &(r.target_from_source * rb.target_from_source),
            &Isometry3::identity(),
        );
        assert!(
            ang < 2.0 * TOL_R && dist < 2.0 * TOL_T,
            "seed {seed} inverse: {ang} rad, {dist} m"
        );
    }
    // Point-to-source-plane needs the source normals, not the target's.
    let c = case(53, 0.0, 0.0);
    let no_source = icp(
        &c.source.points,
        None,
        &c.target.points,
        Some(&c.target.normals),
        &c.target_index,
        &Isometry3::identity(),
        &coarse(IcpMethod::PointToSourcePlane),
    );
    assert!(matches!(
        no_source,
        Err(RegistrationError::MissingNormals {
            what: "source_normals",
            ..
        })
    ));
    let no_target = icp::<GridIndex>(
        &c.source.points,
        Some(&c.source.normals),
        &c.target.points,
        None,
        &c.target_index,
        &Isometry3::identity(),
        &coarse(IcpMethod::PointToSourcePlane),
    );
    assert!(no_target.is_ok(), "{no_target:?}");
}

#[test]
fn generalized_icp_recovers_15_degrees_2_cm() {
    for seed in 0..2 {
        let c = case(80 + seed, 120.0, 0.1);
        let init = perturbed(&c, 800 + seed, 15.0, 0.02);
        let r = coarse_to_fine(&c, &init, IcpMethod::GeneralizedIcp);
        let (ang, dist) = pose_error(&r.target_from_source, &c.truth);
        assert!(r.converged, "seed {seed}: {r:?}");
        assert!(
            ang < TOL_R && dist < TOL_T,
            "seed {seed}: {ang} rad, {dist} m"
        );
    }
    // GICP needs both normal sets.
    let c = case(82, 0.0, 0.0);
    let cfg = coarse(IcpMethod::GeneralizedIcp);
    let r = icp(
        &c.source.points,
        None,
        &c.target.points,
        Some(&c.target.normals),
        &c.target_index,
        &Isometry3::identity(),
        &cfg,
    );
    assert!(matches!(
        r,
        Err(RegistrationError::MissingNormals {
            what: "source_normals",
            ..
        })
    ));
}

#[test]
fn point_to_point_recovers_10_degrees_1_cm() {
    // Point-to-point stops where the nearest-neighbour pairs stop changing, which happens within
    // a fraction of the target spacing of the truth (the sampling "locks" it). A denser target
    // (15000 points, spacing ~1.7 mm) keeps that small; tolerance 0.5 mm and 0.3 deg.
    for seed in 0..2 {
        let mut c = case(10 + seed, 60.0, 0.2);
        let mut rng = common::rng(1000 + seed);
        c.target = common::sample_part(&mut rng, 15000)
            .with_noise(&mut rng, SIGMA)
            .transformed(&c.truth);
        c.target_index = GridIndex::new(&c.target.points, 0.004);
        let init = perturbed(&c, 200 + seed, 10.0, 0.01);
        // Point-to-point creeps along smooth surfaces: its fitness / RMSE change per iteration
        // falls below Open3D's 1e-6 long before the optimum, so that test is switched off (0)
        // and the step-size test decides.
        let cfg = IcpConfig {
            relative_fitness: 0.0,
            relative_rmse: 0.0,
            max_iterations: 300,
            ..coarse(IcpMethod::PointToPoint)
        };
        let first = run(&c, &init, &cfg);
        let fine = IcpConfig {
            max_correspondence_distance: 0.005,
            ..cfg
        };
        let r = run(&c, &first.target_from_source, &fine);
        let (ang, dist) = pose_error(&r.target_from_source, &c.truth);
        assert!(
            ang < 5.2e-3 && dist < 5e-4,
            "seed {seed}: {ang} rad, {dist} m, {r:?}"
        );
    }
}

#[test]
fn point_to_plane_needs_fewer_iterations_than_point_to_point() {
    let c = case(20, 0.0, 0.0);
    let init = perturbed(&c, 300, 5.0, 0.005);
    let cfg = |m| IcpConfig {
        max_correspondence_distance: 0.02,
        max_iterations: 200,
        ..coarse(m)
    };
    let pl = run(&c, &init, &cfg(IcpMethod::PointToPlane));
    let pt = run(&c, &init, &cfg(IcpMethod::PointToPoint));
    assert!(pl.converged && pt.converged);
    assert!(
        pl.iterations < pt.iterations,
        "{} vs {}",
        pl.iterations,
        pt.iterations
    );
}

#[test]
fn forward_and_inverse_compose_to_identity() {
    // Register A -> B and B -> A from perturbed guesses: the two estimates are inverse to each
    // other up to the estimation error of each (tolerance: twice the single-run tolerance).
    let c = case(30, 90.0, 0.3);
    let init = perturbed(&c, 400, 10.0, 0.01);
    let ab = coarse_to_fine(&c, &init, IcpMethod::PointToPlane);
    let back = Case {
        source: c.target.clone(),
        target: c.source.clone(),
        target_index: GridIndex::new(&c.source.points, 0.005),
        truth: c.truth.inverse(),
    };
    let init_back = perturbed(&back, 401, 10.0, 0.01);
    let ba = coarse_to_fine(&back, &init_back, IcpMethod::PointToPlane);
    let (ang, dist) = pose_error(
        &(ab.target_from_source * ba.target_from_source),
        &Isometry3::identity(),
    );
    assert!(
        ang < 2.0 * TOL_R && dist < 2.0 * TOL_T,
        "{ang} rad, {dist} m"
    );
}

#[test]
fn partial_overlap_and_clutter() {
    // The target sees only the half x > -0.01 of the part (in the part frame) plus 20 % uniform
    // clutter; the source is the full model. Fitness is then ~ the overlapping fraction.
    let mut rng = common::rng(40);
    let truth = random_transform(&mut rng, 1.0, 0.4);
    let source = common::sample_part(&mut rng, 3000).with_noise(&mut rng, SIGMA);
    let target = common::sample_part(&mut rng, 6000)
        .crop(|p| p.x > -0.01)
        .with_noise(&mut rng, SIGMA);
    let n = target.points.len();
    let target = target
        .with_uniform_outliers(&mut rng, n / 5, 0.05)
        .transformed(&truth);
    let c = Case {
        target_index: GridIndex::new(&target.points, 0.005),
        source,
        target,
        truth,
    };
    // With a partial target, model points of the unseen half find false partners on the cut edge
    // and the clutter when the gate is wide, so this starts closer (as after RANSAC) with a
    // 1 cm then 5 mm gate.
    let init = perturbed(&c, 500, 3.0, 0.005);
    let cfg = IcpConfig {
        max_correspondence_distance: 0.01,
        ..IcpConfig::default()
    };
    let first = run(&c, &init, &cfg);
    let fine = IcpConfig {
        max_correspondence_distance: 0.005,
        ..cfg
    };
    let r = run(&c, &first.target_from_source, &fine);
    let (ang, dist) = pose_error(&r.target_from_source, &c.truth);
    // Model points just beyond the cut pair with points on the cut edge (within the 5 mm gate)
    // and pull towards the visible half: twice the full-overlap tolerance.
    assert!(
        ang < 2.0 * TOL_R && dist < 2.0 * TOL_T,
        "{ang} rad, {dist} m, {r:?}"
    );
    assert!(r.fitness > 0.5 && r.fitness < 0.8, "{r:?}");
}

#[test]
fn robust_kernels_resist_gross_outliers() {
    // 30 % of the source points are displaced by 8 mm along one fixed direction (e.g. a
    // reflection or a mis-segmented neighbour): they lie inside the 2 cm gate, so least squares
    // averages them in and is pulled by ~ 0.3 * 8 mm along that direction (projected on the
    // normals). Tukey (k = 3 mm) gives them zero weight once the pose is within a few mm; Huber
    // (k = 1 mm) gives them weight ~1/8 and so a smaller bias. Shifted points on faces nearly
    // parallel to the shift keep a point-to-plane residual below k and cannot be told from
    // inliers by any kernel: they leave a residual bias of a fraction of a millimetre, hence
    // the looser tolerance (0.6 mm, 0.3 deg) for the robust runs.
    let c0 = case(50, 20.0, 0.1);
    let mut rng = common::rng(51);
    let mut source = c0.source.clone();
    let shift = common::random_unit(&mut rng) * 0.008;
    let k = source.points.len();
    for i in 0..(k * 3 / 7) {
        // 3/7 of the originals added => 30 % of the final source.
        let p = source.points[i].cast::<f64>() + shift;
        source.points.push(p.cast::<f32>());
        let nn = source.normals[i];
        source.normals.push(nn);
    }
    let c = Case { source, ..c0 };
    let init = perturbed(&c, 52, 2.0, 0.002);
    let cfg = |kernel| IcpConfig {
        max_correspondence_distance: 0.02,
        max_iterations: 100,
        robust_kernel: kernel,
        ..IcpConfig::default()
    };
    let plain = run(&c, &init, &cfg(RobustKernel::None));
    let tukey = run(&c, &init, &cfg(RobustKernel::Tukey(0.003)));
    let huber = run(&c, &init, &cfg(RobustKernel::Huber(0.001)));
    let cauchy = run(&c, &init, &cfg(RobustKernel::Cauchy(0.001)));
    let (_, d_plain) = pose_error(&plain.target_from_source, &c.truth);
    let (a_tukey, d_tukey) = pose_error(&tukey.target_from_source, &c.truth);
    let (_, d_huber) = pose_error(&huber.target_from_source, &c.truth);
    let (_, d_cauchy) = pose_error(&cauchy.target_from_source, &c.truth);
    eprintln!(
        "bias plain {d_plain:.2e} tukey {d_tukey:.2e} huber {d_huber:.2e} cauchy {d_cauchy:.2e}"
    );
    assert!(tukey.converged && huber.converged && cauchy.converged);
    assert!(
        d_plain > 1.5e-3,
        "least squares should be biased: {d_plain}"
    );
    assert!(
        d_tukey < 6e-4 && a_tukey < 5.2e-3,
        "tukey {d_tukey} m {a_tukey} rad"
    );
    assert!(
        d_tukey < d_plain / 4.0,
        "tukey {d_tukey} vs plain {d_plain}"
    );
    assert!(
        d_huber < d_plain / 2.0,
        "huber {d_huber} vs plain {d_plain}"
    );
    assert!(
        d_cauchy < d_plain / 3.0,
        "cauchy {d_cauchy} vs plain {d_plain}"
    );
}

#[test]
fn bit_identical_on_one_and_two_threads() {
    let c = case(60, 45.0, 0.1);
    let init = perturbed(&c, 600, 10.0, 0.01);
    let go = || {
        let mut cfg = coarse(IcpMethod::PointToPlane);
        cfg.robust_kernel = RobustKernel::Huber(0.002);
        run(&c, &init, &cfg)
    };
    let pool = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    };
    let one = pool(1).install(go);
    let two = pool(2).install(go);
    let bits = |r: &IcpResult| {
        let m = r.target_from_source.to_homogeneous();
        let mut v: Vec<u64> = m.iter().map(|x| x.to_bits()).collect();
        v.push(r.fitness.to_bits());
        v.push(r.inlier_rmse.to_bits());
        v.push(r.iterations as u64);
        v
    };
    assert_eq!(bits(&one), bits(&two));
    assert!(one.iterations > 1);
}

/// Normals handed out on request, counting the distinct points asked for.
struct CountingField<'a> {
    normals: &'a [partloc_core::Vector3f],
    asked: Vec<std::sync::atomic::AtomicBool>,
}

impl NormalField for CountingField<'_> {
    fn len(&self) -> usize {
        self.normals.len()
    }
    fn normal(&self, i: usize) -> partloc_core::Vector3f {
        self.asked[i].store(true, std::sync::atomic::Ordering::Relaxed);
        self.normals[i]
    }
}

#[test]
fn normal_field_gives_the_slice_result_and_is_asked_only_for_paired_points() {
    let c = case(80, 10.0, 0.01);
    let init = perturbed(&c, 800, 5.0, 0.005);
    for method in [IcpMethod::PointToPlane, IcpMethod::GeneralizedIcp] {
        let cfg = IcpConfig {
            max_correspondence_distance: 0.005,
            ..coarse(method)
        };
        let field = CountingField {
            normals: &c.target.normals,
            asked: (0..c.target.normals.len())
                .map(|_| std::sync::atomic::AtomicBool::new(false))
                .collect(),
        };
        let lazy = icp_with_normal_field(
            &c.source.points,
            Some(&c.source.normals),
            &c.target.points,
            Some(&field),
            &c.target_index,
            &init,
            &cfg,
        )
        .unwrap();
        let eager = run(&c, &init, &cfg);
        assert_eq!(lazy, eager, "{method:?}");
        let asked = field
            .asked
            .iter()
            .filter(|a| a.load(std::sync::atomic::Ordering::Relaxed))
            .count();
        // Each iteration pairs the 3000 source points with at most 3000 of the 5000 target
        // points; as the pose settles the union over iterations grows little beyond that
        // (measured: 3489), so a field that is asked for everything fails.
        assert!(
            asked > c.source.points.len() / 2 && asked < 4000,
            "{method:?}: {asked}"
        );
    }
}

#[test]
fn input_errors() {
    let c = case(70, 0.0, 0.0);
    let id = Isometry3::identity();
    let cfg = IcpConfig::default();
    let no_normals = icp(
        &c.source.points,
        None,
        &c.target.points,
        None,
        &c.target_index,
        &id,
        &cfg,
    );
    assert!(matches!(
        no_normals,
        Err(RegistrationError::MissingNormals { .. })
    ));
    let short = icp(
        &c.source.points,
        None,
        &c.target.points,
        Some(&c.target.normals[..10]),
        &c.target_index,
        &id,
        &cfg,
    );
    assert!(matches!(
        short,
        Err(RegistrationError::LengthMismatch { .. })
    ));
    let bad = IcpConfig {
        max_correspondence_distance: -1.0,
        ..cfg
    };
    assert!(
        icp(
            &c.source.points,
            None,
            &c.target.points,
            Some(&c.target.normals),
            &c.target_index,
            &id,
            &bad
        )
        .is_err()
    );
    assert!(
        icp(
            &[],
            None,
            &c.target.points,
            Some(&c.target.normals),
            &c.target_index,
            &id,
            &cfg
        )
        .is_err()
    );
    let wrong_index = GridIndex::new(&c.source.points, 0.01);
    assert!(matches!(
        icp(
            &c.source.points,
            None,
            &c.target.points,
            Some(&c.target.normals),
            &wrong_index,
            &id,
            &cfg
        ),
        Err(RegistrationError::IndexMismatch { .. })
    ));
    // No correspondence at all (source moved far away): not an error, a non-converged result.
    let far = Isometry3::translation(10.0, 0.0, 0.0);
    let r = icp(
        &c.source.points,
        None,
        &c.target.points,
        Some(&c.target.normals),
        &c.target_index,
        &far,
        &cfg,
    )
    .unwrap();
    assert!(!r.converged && r.fitness == 0.0 && r.iterations == 0);
    assert_eq!(c.target_index.len(), c.target.points.len());
}

#[test]
fn flat_target_leaves_unobserved_directions_alone() {
    // A plane constrains only 3 of 6 degrees of freedom (normal offset and two tilts): the
    // point-to-plane system is singular and the minimum-norm step must fix the offset without
    // inventing in-plane motion. NaN points (holes of an organized cloud) are ignored.
    use rand::RngExt;
    let mut rng = common::rng(90);
    let plane = |rng: &mut rand_pcg::Pcg64, n: usize| -> Vec<partloc_core::Point3f> {
        (0..n)
            .map(|_| {
                partloc_core::Point3f::new(
                    rng.random_range(-0.1..0.1),
                    rng.random_range(-0.1..0.1),
                    0.0,
                )
            })
            .collect()
    };
    let mut source = plane(&mut rng, 2000);
    source[7] = partloc_core::Point3f::new(f32::NAN, 0.0, 0.0);
    let target = plane(&mut rng, 4000);
    let normals = vec![partloc_core::Vector3f::z(); target.len()];
    let index = GridIndex::new(&target, 0.01);
    let init = Isometry3::translation(0.0, 0.0, 0.004);
    let cfg = IcpConfig {
        max_correspondence_distance: 0.02,
        ..IcpConfig::default()
    };
    let r = icp(&source, None, &target, Some(&normals), &index, &init, &cfg).unwrap();
    let t = r.target_from_source.translation.vector;
    assert!(t.z.abs() < 1e-6, "{r:?}");
    assert!(t.x.abs() < 1e-9 && t.y.abs() < 1e-9, "{r:?}");
    assert!(r.target_from_source.rotation.angle() < 1e-6, "{r:?}");
    // Fitness counts finite source points only.
    assert_eq!(r.num_correspondences, 1999);
    assert_eq!(r.fitness, 1.0);
}
