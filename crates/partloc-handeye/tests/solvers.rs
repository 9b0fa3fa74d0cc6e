#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Every solver recovers the exact transforms from noise-free synthetic data, in both set-ups.

use partloc_core::Isometry3;
use partloc_handeye::axxb::{self, motions_for_base_side, motions_for_tool_side};
use partloc_handeye::refine::{self, CornerView, Fixed};
use partloc_handeye::synthetic::{SyntheticOptions, generate};
use partloc_handeye::{
    HandEyeOptions, Observation, Setup, axzb, calibrate_handeye, chain, geometry::pose_distance,
    pnp,
};
use proptest::prelude::*;

fn data(
    setup: Setup,
    seed: u64,
    n: usize,
) -> (
    Vec<Isometry3>,
    Vec<Isometry3>,
    partloc_handeye::synthetic::SyntheticData,
) {
    let d = generate(
        setup,
        &SyntheticOptions {
            n,
            seed,
            random_mounts: true,
            ..SyntheticOptions::default()
        },
    );
    assert_eq!(d.base_from_tcp.len(), n);
    let b: Vec<Isometry3> = match setup {
        Setup::EyeToHand => d.camera_from_target.clone(),
        Setup::EyeInHand => d.camera_from_target.iter().map(|p| p.inverse()).collect(),
    };
    (d.base_from_tcp.clone(), b, d)
}

fn assert_exact(label: &str, est: &Isometry3, truth: &Isometry3, tol: f64) {
    let (r, t) = pose_distance(est, truth);
    assert!(
        r < tol && t < tol,
        "{label}: rotation error {r:.3e} rad, translation error {t:.3e} m"
    );
}

fn check_all(setup: Setup, seed: u64) {
    let (a, b, d) = data(setup, seed, 8);
    let tol = 1e-9;
    for (name, f) in [
        ("tsai", axxb::tsai_lenz as fn(&[axxb::MotionPair]) -> _),
        ("park", axxb::park_martin),
        ("daniilidis", axxb::daniilidis),
    ] {
        let x = f(&motions_for_tool_side(&a, &b)).unwrap();
        assert_exact(&format!("{name} X seed {seed}"), &x, &d.x, tol);
        let z = f(&motions_for_base_side(&a, &b)).unwrap();
        assert_exact(&format!("{name} Z seed {seed}"), &z, &d.z, tol);
    }
    let s = axzb::shah(&a, &b).unwrap();
    assert_exact("shah X", &s.x, &d.x, tol);
    assert_exact("shah Z", &s.z, &d.z, tol);
    let l = axzb::li(&a, &b).unwrap();
    assert_exact("li X", &l.x, &d.x, tol);
    assert_exact("li Z", &l.z, &d.z, tol);
    // Chain-and-average with the known mounting (tool side X known -> Z, and vice versa).
    let zs = chain::chain_base_side(&a, &b, &d.x);
    assert_exact("chain Z", &chain::pose_statistics(&zs).mean, &d.z, tol);
    let xs = chain::chain_tool_side(&a, &b, &d.z);
    assert_exact("chain X", &chain::pose_statistics(&xs).mean, &d.x, tol);
    // Joint refinement from a perturbed start.
    let dx = Isometry3::new(
        nalgebra::Vector3::new(0.003, -0.002, 0.004),
        nalgebra::Vector3::new(0.01, -0.02, 0.015),
    );
    let x0 = d.x * dx;
    let z0 = dx * d.z;
    let views: Vec<CornerView> = d
        .corners
        .iter()
        .map(|c| CornerView {
            object: d.object_points.clone(),
            image: c.clone(),
        })
        .collect();
    let r = refine::refine_reprojection(setup, &d.camera, &a, &views, &x0, &z0, Fixed::None);
    assert_exact("reprojection refinement X", &r.x, &d.x, tol);
    assert_exact("reprojection refinement Z", &r.z, &d.z, tol);
    let r = refine::refine_poses(&a, &b, &x0, &z0, 1e-3, 1e-3, Fixed::None);
    assert_exact("pose refinement X", &r.x, &d.x, tol);
    assert_exact("pose refinement Z", &r.z, &d.z, tol);
    // The whole pipeline (PnP, closed form, joint refinement) on the noise-free corners.
    let obs: Vec<Observation> = d
        .corners
        .iter()
        .map(|c| Observation::Corners {
            object_points: d.object_points.clone(),
            image_points: c.clone(),
        })
        .collect();
    let opts = HandEyeOptions {
        leave_one_out: false,
        ..HandEyeOptions::default()
    };
    let r = calibrate_handeye(setup, &a, &obs, &d.camera, &opts).unwrap();
    let (cam, tgt) = match setup {
        Setup::EyeToHand => (d.z, d.x),
        Setup::EyeInHand => (d.x, d.z),
    };
    assert_exact("calibrate_handeye camera", &r.camera_mount, &cam, tol);
    assert_exact("calibrate_handeye target", &r.target_mount, &tgt, tol);
    // PnP on every image.
    for (k, c) in d.corners.iter().enumerate() {
        let p =
            pnp::solve_pnp(&d.object_points, c, &d.camera, &pnp::PnpOptions::default()).unwrap();
        assert_exact(
            &format!("pnp image {k}"),
            &p.camera_from_target,
            &d.camera_from_target[k],
            tol,
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]
    #[test]
    fn all_solvers_exact_eye_to_hand(seed in 0u64..1_000_000) {
        check_all(Setup::EyeToHand, seed);
    }

    #[test]
    fn all_solvers_exact_eye_in_hand(seed in 0u64..1_000_000) {
        check_all(Setup::EyeInHand, seed);
    }
}
