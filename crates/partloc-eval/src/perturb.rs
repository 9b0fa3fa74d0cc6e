//! Seeded results lists made from the ground truth: known-answer input for evaluators.
//!
//! [`perturbed_results`] visits every ground-truth instance of the dataset (scenes, images and
//! instances in file order) and draws from one `Pcg64::seed_from_u64(seed)` stream:
//! - `u < missing`: no estimate (a miss);
//! - `u < missing + wrong`: a wildly wrong estimate: uniformly random rotation (Shoemake 1992)
//!   and the true translation moved 30 .. 150 mm in a random direction;
//! - otherwise a small error: rotation by `0.05 .. max_rot_deg` degrees about a random axis
//!   (applied in the camera frame, `R_e = R_delta R_g`) and translation moved by
//!   `0 .. max_trans_mm` in a random direction;
//! - each estimate gets a score uniform in `0.1 .. 1`; with probability `duplicate`, a second,
//!   wildly wrong estimate with half the score is added (it must be ignored when only the best
//!   `inst_count` count).
//!
//! Each image gets one time, uniform in `0.05 .. 2` s, or -1 (unknown) with probability 0.1.

use nalgebra::{Quaternion, Translation3, UnitQuaternion, Vector3};
use partloc_core::Isometry3;
use partloc_io::bop::{BopDataset, BopResult};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

/// Parameters of [`perturbed_results`].
#[derive(Debug, Clone, PartialEq)]
pub struct PerturbParams {
    /// Fraction of instances without estimate.
    pub missing: f64,
    /// Fraction of instances with a wildly wrong estimate.
    pub wrong: f64,
    /// Largest rotation error of the small perturbations, degrees.
    pub max_rot_deg: f64,
    /// Largest translation error of the small perturbations, mm.
    pub max_trans_mm: f64,
    /// Probability of an extra, lower-scored wrong estimate.
    pub duplicate: f64,
}

impl Default for PerturbParams {
    fn default() -> Self {
        PerturbParams {
            missing: 0.1,
            wrong: 0.1,
            max_rot_deg: 6.0,
            max_trans_mm: 6.0,
            duplicate: 0.1,
        }
    }
}

fn unit_vector(rng: &mut Pcg64) -> Vector3<f64> {
    let z: f64 = rng.random_range(-1.0..1.0);
    let phi: f64 = rng.random_range(0.0..std::f64::consts::TAU);
    let r = (1.0 - z * z).sqrt();
    Vector3::new(r * phi.cos(), r * phi.sin(), z)
}

fn random_rotation(rng: &mut Pcg64) -> UnitQuaternion<f64> {
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    let (t2, t3) = (std::f64::consts::TAU * u2, std::f64::consts::TAU * u3);
    UnitQuaternion::from_quaternion(Quaternion::new(
        b * t3.cos(),
        a * t2.sin(),
        a * t2.cos(),
        b * t3.sin(),
    ))
}

fn wrong_pose(rng: &mut Pcg64, gt: &Isometry3) -> Isometry3 {
    let off = unit_vector(rng) * rng.random_range(0.030..0.150);
    Isometry3::from_parts(
        Translation3::from(gt.translation.vector + off),
        random_rotation(rng),
    )
}

/// A results list from the dataset's ground truth with seeded errors (see the module doc).
pub fn perturbed_results(
    dataset: &BopDataset,
    params: &PerturbParams,
    seed: u64,
) -> Vec<BopResult> {
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut out = Vec::new();
    for s in &dataset.scenes {
        for im in &s.images {
            let time_s = if rng.random::<f64>() < 0.1 {
                -1.0
            } else {
                rng.random_range(0.05..2.0)
            };
            for g in &im.gt {
                let u: f64 = rng.random();
                if u < params.missing {
                    continue;
                }
                let gt = &g.camera_from_model;
                let pose = if u < params.missing + params.wrong {
                    wrong_pose(&mut rng, gt)
                } else {
                    let axis = unit_vector(&mut rng);
                    let ang = rng
                        .random_range(0.05..params.max_rot_deg.max(0.06))
                        .to_radians();
                    let dr = UnitQuaternion::from_scaled_axis(axis * ang);
                    let dt = unit_vector(&mut rng)
                        * rng.random_range(0.0..params.max_trans_mm.max(1e-3))
                        * 1e-3;
                    Isometry3::from_parts(
                        Translation3::from(gt.translation.vector + dt),
                        dr * gt.rotation,
                    )
                };
                let score = rng.random_range(0.1..1.0);
                out.push(BopResult {
                    scene_id: s.scene_id,
                    im_id: im.im_id,
                    obj_id: g.obj_id,
                    score,
                    camera_from_model: pose,
                    time_s,
                });
                if rng.random::<f64>() < params.duplicate {
                    out.push(BopResult {
                        scene_id: s.scene_id,
                        im_id: im.im_id,
                        obj_id: g.obj_id,
                        score: 0.5 * score,
                        camera_from_model: wrong_pose(&mut rng, gt),
                        time_s,
                    });
                }
            }
        }
    }
    out
}
