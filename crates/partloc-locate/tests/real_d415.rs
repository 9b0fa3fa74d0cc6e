//! The thesis's RealSense D415 recordings: exact template offsets, the 20 mm x sweep, the
//! multi-template scenes and the part standing on its end.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use partloc_core::PointCloud;
use partloc_locate::{LocateConfig, LocateResult, Model, ModelKind, Scene, locate};
use partloc_testdata::data_dir;
use std::path::Path;

fn template(data: &Path, k: usize, config: &LocateConfig) -> Model {
    let path = data.join(format!("clouds/d415_templates/template{k}.ply"));
    let cloud = partloc_io::ply::read_ply(&path).unwrap().cloud;
    Model::from_cloud(
        &format!("template{k}"),
        &cloud,
        ModelKind::PartialView,
        config,
    )
    .unwrap()
}

/// The relay's CAD mesh (metres) prepared as a model.
fn relay_cad(data: &Path, config: &LocateConfig) -> Model {
    let mesh = partloc_io::read_mesh(data.join("clouds/models/relay_cad_mesh_m.ply")).unwrap();
    Model::from_mesh("relay_cad_mesh_m", &mesh, config).unwrap()
}

fn scene_cloud(data: &Path, rel: &str) -> PointCloud {
    partloc_io::read_cloud(data.join("clouds").join(rel)).unwrap()
}

fn run(data: &Path, scene: &str, templates: &[usize]) -> LocateResult {
    let config = LocateConfig::default();
    let models: Vec<Model> = templates
        .iter()
        .map(|&k| template(data, k, &config))
        .collect();
    let voxel = models[0].voxel;
    let scene = Scene::prepare(&scene_cloud(data, scene), voxel, &config).unwrap();
    locate(&scene, &models, &config).unwrap()
}

fn angle_deg(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    a.rotation.angle_to(&b.rotation).to_degrees()
}

#[test]
fn template_offsets_are_exact() {
    let Some(data) = data_dir() else { return };
    for (k, scene, t) in [
        (
            1,
            "d415_template_scenes/scene_0_base_link.pcd",
            [0.595, 0.027, 0.0],
        ),
        (
            2,
            "d415_template_scenes/scene_1_base_link.pcd",
            [0.595, 0.045, 0.0],
        ),
    ] {
        let r = run(&data, scene, &[k]);
        let c = r.found.expect("template must be found in its own scene");
        let truth = Isometry3::from_parts(
            Translation3::new(t[0], t[1], t[2]),
            UnitQuaternion::identity(),
        );
        let dt = (c.scene_from_model.translation.vector - truth.translation.vector).norm();
        let dr = angle_deg(&c.scene_from_model, &truth);
        eprintln!(
            "template{k} in {scene}: dt {:.3} mm, dr {:.3} deg, fitness {:.3}",
            dt * 1e3,
            dr,
            c.fitness
        );
        assert!(
            dt < 0.002,
            "template{k}: translation error {:.2} mm",
            dt * 1e3
        );
        assert!(dr < 1.0, "template{k}: rotation error {dr:.2} deg");
    }
}

#[test]
fn x_sweep_steps_are_20_mm() {
    let Some(data) = data_dir() else { return };
    let poses: Vec<Isometry3<f64>> = (0..4)
        .map(|i| {
            let r = run(
                &data,
                &format!("d415_x_sweep/scene_{i}_base_link.pcd"),
                &[1],
            );
            r.found
                .unwrap_or_else(|| panic!("x sweep scene {i}: not found"))
                .scene_from_model
        })
        .collect();
    for (i, (step, dr)) in sweep_steps("x sweep", &poses) {
        assert!(
            (step - Vector3::new(0.020, 0.0, 0.0)).norm() < 0.003,
            "step {i}: {:?}",
            step
        );
        assert!(dr < 2.0, "step {i}: rotation differs by {dr:.2} deg");
    }
}

/// Consecutive poses of a sweep: for each `i >= 1`, the translation from pose `i - 1` to pose
/// `i` (metres) and the rotation between them (degrees), printed under `label`.
fn sweep_steps(label: &str, poses: &[Isometry3<f64>]) -> Vec<(usize, (Vector3<f64>, f64))> {
    (1..poses.len())
        .map(|i| {
            let step = poses[i].translation.vector - poses[i - 1].translation.vector;
            let dr = angle_deg(&poses[i], &poses[i - 1]);
            eprintln!(
                "{label} {}->{}: step [{:.2}, {:.2}, {:.2}] mm, rotation {:.2} deg",
                i - 1,
                i,
                step.x * 1e3,
                step.y * 1e3,
                step.z * 1e3,
                dr
            );
            (i, (step, dr))
        })
        .collect()
}

/// The thesis's scores of a pose (Open3D's `evaluate_registration` at 5 mm): the fraction of the
/// template file's points with a point of the scene file within 5 mm, and the RMS distance of
/// those pairs. Both clouds as read, without any processing of partloc's.
fn thesis_scores(data: &Path, scene: &str, c: &partloc_locate::Candidate, k: usize) -> (f64, f64) {
    use partloc_core::knn::NearestNeighbors;
    let path = data.join(format!("clouds/d415_templates/template{k}.ply"));
    let template = partloc_io::ply::read_ply(&path).unwrap().cloud;
    let scene_points: Vec<_> = scene_cloud(data, scene)
        .points
        .into_iter()
        .filter(|p| p.x.is_finite() && p.y.is_finite() && p.z.is_finite())
        .collect();
    let tree = partloc_cloud::KdTree::new(&scene_points).unwrap();
    let pose = c.scene_from_model.cast::<f32>();
    let (mut inliers, mut sum) = (0usize, 0.0f64);
    for p in &template.points {
        if let Some(n) = tree.nearest(&(pose * p))
            && n.dist2 <= 0.005f32 * 0.005
        {
            inliers += 1;
            sum += n.dist2 as f64;
        }
    }
    (
        inliers as f64 / template.points.len() as f64,
        (sum / inliers.max(1) as f64).sqrt(),
    )
}

#[test]
fn multi_template_scenes_match_the_thesis_or_better() {
    let Some(data) = data_dir() else { return };
    // Thesis best fitness and RMSE (thesis_fitness_rmse.csv).
    for (scene, fit, rmse) in [
        (
            "d415_multi_template/scene_08_base_link.pcd",
            0.9939531368102796,
            0.000951167372449293,
        ),
        (
            "d415_multi_template/scene_10_base_link.pcd",
            0.9523248969982343,
            0.0011877343318289991,
        ),
    ] {
        let r = run(&data, scene, &[1, 2, 3, 4]);
        let c = r.found.unwrap_or_else(|| panic!("{scene}: not found"));
        let k = c.model_index + 1;
        let (f5, r5) = thesis_scores(&data, scene, &c, k);
        eprintln!(
            "{scene}: template{k}, fitness {:.6} rmse {:.4} mm (5 mm threshold, as the thesis); ours {:.4} / {:.3} mm",
            f5,
            r5 * 1e3,
            c.fitness,
            c.rmse * 1e3
        );
        // At least the thesis's figures, computed the thesis's way.
        assert!(f5 >= fit, "{scene}: fitness {f5:.4} < thesis {fit:.4}");
        assert!(
            r5 <= rmse,
            "{scene}: rmse {:.3} mm > thesis {:.3} mm",
            r5 * 1e3,
            rmse * 1e3
        );
    }
}

#[test]
fn part_on_its_end_is_not_a_confident_wrong_pose() {
    let Some(data) = data_dir() else { return };
    let r = run(
        &data,
        "d415_multi_template/scene_13_base_link.pcd",
        &[1, 2, 3, 4],
    );
    if let Some(b) = r.best() {
        eprintln!(
            "scene_13 best: {} fitness {:.3} rmse {:.3} mm",
            b.model_name,
            b.fitness,
            b.rmse * 1e3
        );
    }
    assert!(
        r.found.is_none(),
        "scene_13: no template shows this placement, yet one was accepted"
    );
}

#[test]
fn same_answer_on_one_and_two_threads() {
    let Some(data) = data_dir() else { return };
    let go = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run(&data, "d415_multi_template/scene_10_base_link.pcd", &[3, 4]))
    };
    let a = go(1);
    let b = go(2);
    assert_eq!(a.candidates, b.candidates);
}

/// The CAD path runs its hypotheses side by side and builds its indexes while the votes are
/// counted: the same candidates (poses and scores, bit for bit) on one, two and three threads,
/// on the scene where the relay stands on its end (the most hypotheses refined).
#[test]
fn cad_mesh_gives_the_same_answer_on_any_thread_count() {
    let Some(data) = data_dir() else { return };
    let config = LocateConfig::default();
    let model = relay_cad(&data, &config);
    let cloud = scene_cloud(&data, "d415_multi_template/scene_13_base_link.pcd");
    let go = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let scene = Scene::prepare(&cloud, model.voxel, &config).unwrap();
                locate(&scene, std::slice::from_ref(&model), &config).unwrap()
            })
    };
    let one = go(1);
    assert!(one.found.is_some(), "scene_13: CAD mesh not found");
    for threads in [2, 3] {
        assert_eq!(one.candidates, go(threads).candidates, "{threads} threads");
    }
}

/// The relay's CAD mesh as the only model in the real D415 x sweep: found in all four scenes,
/// consecutive poses 20 mm apart within 3 mm (the step's length, and its x component) and within
/// 2 degrees. Measured when written: steps [21.5, -1.0, 1.0], [18.9, 3.1, 1.0] and
/// [22.0, -0.6, -0.2] mm; the templates see the same 2.5-3 mm sideways drift in the second step
/// (the part was moved by hand), so the step is not compared with (20, 0, 0) as a vector.
#[test]
fn cad_mesh_reproduces_the_x_sweep() {
    let Some(data) = data_dir() else { return };
    let config = LocateConfig::default();
    let model = relay_cad(&data, &config);
    let poses: Vec<Isometry3<f64>> = (0..4)
        .map(|i| {
            let cloud = scene_cloud(&data, &format!("d415_x_sweep/scene_{i}_base_link.pcd"));
            let scene = Scene::prepare(&cloud, model.voxel, &config).unwrap();
            let r = locate(&scene, std::slice::from_ref(&model), &config).unwrap();
            r.found
                .unwrap_or_else(|| panic!("x sweep scene {i}: CAD mesh not found"))
                .scene_from_model
        })
        .collect();
    for (i, (step, dr)) in sweep_steps("CAD x sweep", &poses) {
        assert!(
            (step.norm() - 0.020).abs() < 0.003 && (step.x - 0.020).abs() < 0.003,
            "step {i}: {step:?}"
        );
        assert!(dr < 2.0, "step {i}: rotation differs by {dr:.2} deg");
    }
}

/// The CAD mesh's poses agree with template1's through the template frame: the template-to-CAD
/// transform measured in template1's own scene predicts the CAD pose in every x-sweep scene from
/// the template pose there, within the 3 mm and 2 degrees. Measured when written (CAD
/// fine ICP with the symmetric objective): the part's centre within 0.52-0.61 mm, the rotation
/// within 1.83, 0.81, 0.98 and 0.53 degrees (point-to-plane: 1.36 / 0.67 / 0.79 / 0.89 mm, 2.28
/// / 0.99 / 1.32 / 0.98 degrees). What is left of scene_0's 1.8 degrees is a turn about the
/// relay's 18 mm axis, which its large side face (most of what the sensor sees) does not fix.
#[test]
fn cad_and_template_poses_agree_through_the_template_frame() {
    let Some(data) = data_dir() else { return };
    let config = LocateConfig::default();
    let cad = relay_cad(&data, &config);
    let tpl = template(&data, 1, &config);
    let pose = |model: &Model, scene: &str| -> Isometry3<f64> {
        let cloud = scene_cloud(&data, scene);
        let s = Scene::prepare(&cloud, model.voxel, &config).unwrap();
        locate(&s, std::slice::from_ref(model), &config)
            .unwrap()
            .found
            .unwrap_or_else(|| panic!("{scene}: {} not found", model.name))
            .scene_from_model
    };
    let own = "d415_template_scenes/scene_0_base_link.pcd";
    let template_from_cad = pose(&tpl, own).inverse() * pose(&cad, own);
    // The relay's centre in the CAD frame (corner at the origin, 18 x 92 x 64 mm).
    let centre = nalgebra::Point3::new(0.009, 0.046, 0.032);
    for i in 0..4 {
        let scene = format!("d415_x_sweep/scene_{i}_base_link.pcd");
        let predicted = pose(&tpl, &scene) * template_from_cad;
        let found = pose(&cad, &scene);
        let dt = (predicted * centre - found * centre).norm();
        let dr = angle_deg(&predicted, &found);
        eprintln!(
            "x sweep scene {i}: CAD vs template {:.2} mm, {dr:.2} deg",
            dt * 1e3
        );
        assert!(dt < 0.003, "scene {i}: centres {:.2} mm apart", dt * 1e3);
        assert!(dr < 2.0, "scene {i}: rotations {dr:.2} deg apart");
    }
}

/// The relay standing "on its narrow end" in scene_13 cannot stand upright: the CAD mesh's flat
/// end is only 14.6 mm deep (z 8.5..23.1 mm) and its centre of mass (z ~32 mm) lies beyond it, so
/// the stable placements with the long axis up lean on the 40 mm shoulder face, 32 degrees from
/// upright, 87.5 mm tall. The scan agrees: the part's points rise 87.5 mm above the table (an
/// upright relay would reach 92.1 mm). Measured when written: resting poses 18.0 mm (two, lying
/// flat), 64.1 mm (two, on the DIN-rail side and the front) and 87.5 mm (two shoulders, tilt
/// 32.2 deg); scene_13's highest off-table point 87.5 mm above the fitted plane. Tolerances: 0.5 mm
/// on mesh heights (the dense grid rounds corners by under a third of a voxel, 1.4 mm, and the hull
/// keeps the outermost samples), 1 degree on the tilt, 3 mm on the scan's top (D415 noise at 0.5 m
/// is ~1-2 mm; the top is the maximum of ~250 points there).
#[test]
fn relay_on_its_end_leans_on_its_shoulder() {
    let Some(data) = data_dir() else { return };
    let config = LocateConfig::default();
    let model = relay_cad(&data, &config);
    let rests = model.resting_poses();
    let mut heights: Vec<f64> = rests.iter().map(|r| r.height * 1e3).collect();
    heights.sort_by(f64::total_cmp);
    eprintln!("relay resting heights (mm): {heights:.1?}");
    assert_eq!(heights.len(), 6, "{heights:?}");
    for (h, want) in heights.iter().zip([18.0, 18.0, 64.1, 64.1, 87.5, 87.5]) {
        assert!((h - want).abs() < 0.5, "{heights:?}");
    }
    // No placement with the long axis (model y) up; the tallest lean 32 degrees.
    for r in rests {
        let tilt = r.face_normal.y.abs().acos().to_degrees();
        assert!(tilt > 20.0, "an upright placement: {r:?}");
        if r.height > 0.08 {
            assert!((tilt - 32.2).abs() < 1.0, "{tilt}");
        }
    }
    let cloud = scene_cloud(&data, "d415_multi_template/scene_13_base_link.pcd");
    let scene = Scene::prepare(&cloud, model.voxel, &config).unwrap();
    let (n, d) = scene.plane.unwrap();
    // The part: off-table points within 8 cm (horizontally) of where it stands.
    let top = scene
        .dense_points
        .iter()
        .filter(|p| (p.x - 0.486).hypot(p.y - 0.039) < 0.08)
        .map(|p| n.dot(&p.coords.cast::<f64>()) + d)
        .fold(f64::NEG_INFINITY, f64::max);
    eprintln!(
        "scene_13: top of the part {:.1} mm above the table",
        top * 1e3
    );
    assert!((top - 0.0875).abs() < 0.003, "{top}");
}

/// The relay's CAD mesh finds the relay standing on its narrow end in scene_13 (no template
/// shows that placement), in a pose that stands as the part can: leaning on its shoulder (long
/// axis 32.2 degrees from the table normal, see `relay_on_its_end_leans_on_its_shoulder`), its
/// top as high above the table as the scan's (87.5 mm), the scan's points on its surface.
/// Measured when written: fitness 0.960 (the pose before the fine ICP, which lowers it to
/// 0.843), tilt 29.6 degrees, top 86.1 mm, 91.9 % of the scan's 2339 part points within 4 mm of
/// the model. Tolerances: 5 degrees on the tilt and 4 mm on the top (what a millimetre-level fit
/// of a 92 mm part on a table of 2.3 mm RMS leaves), 80 % of the scan (the 8 cm disc around the
/// part also holds a few points of the paper board and stray pixels).
#[test]
fn cad_mesh_finds_the_relay_on_its_end() {
    let Some(data) = data_dir() else { return };
    let config = LocateConfig::default();
    let model = relay_cad(&data, &config);
    let cloud = scene_cloud(&data, "d415_multi_template/scene_13_base_link.pcd");
    let scene = Scene::prepare(&cloud, model.voxel, &config).unwrap();
    let r = locate(&scene, std::slice::from_ref(&model), &config).unwrap();
    let c = r.found.clone().unwrap_or_else(|| {
        panic!(
            "scene_13: the CAD mesh was not found (best fitness {:?})",
            r.best().map(|b| b.fitness)
        )
    });
    let (n, d) = scene.plane.unwrap();
    let pose = c.scene_from_model;
    let tilt = (pose.rotation * Vector3::y())
        .dot(&n)
        .abs()
        .acos()
        .to_degrees();
    let heights: Vec<f64> = model
        .dense_points
        .iter()
        .map(|p| n.dot(&(pose * p.cast::<f64>()).coords) + d)
        .collect();
    let top = heights.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    // The scan's part: off-table points within 8 cm (horizontally) of where it stands.
    let part: Vec<_> = scene
        .dense_points
        .iter()
        .filter(|p| (p.x - 0.486).hypot(p.y - 0.039) < 0.08)
        .filter(|p| n.dot(&p.coords.cast::<f64>()) + d > scene.plane_band)
        .collect();
    // The scan's part is explained: its points lie on the model's surface at the pose.
    let model_tree = partloc_cloud::KdTree::new(&model.dense_points).unwrap();
    let model_from_scene = pose.inverse().cast::<f32>();
    let on_model = part
        .iter()
        .filter(|p| {
            use partloc_core::knn::NearestNeighbors;
            model_tree
                .nearest(&(model_from_scene * **p))
                .is_some_and(|nb| nb.dist2 <= 0.004f32 * 0.004)
        })
        .count() as f64
        / part.len() as f64;
    eprintln!(
        "scene_13 CAD: fitness {:.3}, tilt {tilt:.1} deg, top {:.1} mm, {:.1} % of the scan's {} part points within 4 mm of the model",
        c.fitness,
        top * 1e3,
        on_model * 100.0,
        part.len()
    );
    assert!((tilt - 32.2).abs() < 5.0, "tilt {tilt:.1} deg");
    assert!((top - 0.0875).abs() < 0.004, "top {:.1} mm", top * 1e3);
    assert!(
        on_model > 0.8,
        "{:.1} % of the scan on the model",
        on_model * 100.0
    );
}

/// Every real D415 scene searched with the relay's older, thinner mesh
/// (`relay_cad_mesh_v1_m.ply`: 24 % of its surface lies over 3 mm from the part's): no
/// confident wrong pose. Where it is accepted, it agrees with the right mesh's pose (both meshes
/// share the frame: corner at the origin, 18 x 92 x 64 mm) within 5 mm at the part's centre and
/// 5 degrees. Regression: in multi_template scene_10 the older mesh was reported turned end for
/// end (180 deg off, fitness 0.969): its twin now stands as a rival (within 3.2 % of its chamfer
/// cost) and the answer is ambiguous, both poses listed, one of them the right one.
#[test]
fn regression_older_relay_mesh_turned_end_for_end_is_ambiguous() {
    let Some(data) = data_dir() else { return };
    let config = LocateConfig::default();
    let right = relay_cad(&data, &config);
    let mesh = partloc_io::read_mesh(data.join("clouds/models/relay_cad_mesh_v1_m.ply")).unwrap();
    let older = Model::from_mesh("relay_cad_mesh_v1_m", &mesh, &config).unwrap();
    let centre = nalgebra::Point3::new(0.009, 0.046, 0.032);
    let close = |a: &Isometry3<f64>, b: &Isometry3<f64>| {
        (a * centre - b * centre).norm() < 0.005 && angle_deg(a, b) < 5.0
    };
    let scenes = [
        "d415_template_scenes/scene_0",
        "d415_template_scenes/scene_1",
        "d415_x_sweep/scene_0",
        "d415_x_sweep/scene_1",
        "d415_x_sweep/scene_2",
        "d415_x_sweep/scene_3",
        "d415_multi_template/scene_08",
        "d415_multi_template/scene_10",
        "d415_multi_template/scene_13",
    ];
    for name in scenes {
        let cloud = scene_cloud(&data, &format!("{name}_base_link.pcd"));
        let scene = Scene::prepare(&cloud, right.voxel, &config).unwrap();
        let truth = locate(&scene, std::slice::from_ref(&right), &config)
            .unwrap()
            .found
            .unwrap_or_else(|| panic!("{name}: the right mesh not found"))
            .scene_from_model;
        let r = locate(&scene, std::slice::from_ref(&older), &config).unwrap();
        if let Some(c) = &r.found {
            assert!(
                close(&c.scene_from_model, &truth),
                "{name}: the older mesh accepted {:.1} deg from the right pose",
                angle_deg(&c.scene_from_model, &truth)
            );
            assert!(c.refused_by().is_empty());
        }
        if name.ends_with("scene_10") {
            let c = &r.candidates[0];
            assert!(
                r.found.is_none() && c.ambiguous,
                "{name}: {:?}",
                c.refused_by()
            );
            assert_eq!(c.refused_by(), ["rival_cost_excess"]);
            assert_eq!(r.verdict().name(), "ambiguous");
            let rival = c.rival.as_ref().unwrap();
            assert!(rival.rotation_deg > 170.0, "{:.1} deg", rival.rotation_deg);
            assert!(
                close(&c.scene_from_model, &truth) || close(&rival.scene_from_model, &truth),
                "{name}: neither pose is the right one"
            );
        }
    }
}
