//! The thesis's Orbbec Astra recording: a coarser scan than the D415's (570 px at 0.98 m), as
//! recorded (base frame, invalid pixels at the camera) and as a driver delivers it (camera frame,
//! invalid pixels dropped).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};
use partloc_core::{Point3f, PointCloud};
use partloc_locate::{LocateConfig, LocateResult, Model, Scene, locate};
use partloc_testdata::data_dir;

/// `base_from_camera` of the Astra (`handeye/reference_transforms.yaml`, `astra_manual`,
/// printed to 7 digits and re-orthonormalized here).
fn base_from_camera() -> Isometry3<f64> {
    let m = Matrix3::new(
        -0.0042983, 0.6532477, -0.7571321, 0.9999467, -0.0042983, -0.0093854, -0.0093854,
        -0.7571321, -0.6531944,
    );
    Isometry3::from_parts(
        Translation3::new(1.20563195, 0.11559001, 0.55303995),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&m)),
    )
}

fn run(cloud: &PointCloud, model: &Model, config: &LocateConfig) -> (LocateResult, Scene) {
    let scene = Scene::prepare(cloud, model.voxel, config).unwrap();
    (
        locate(&scene, std::slice::from_ref(model), config).unwrap(),
        scene,
    )
}

/// The relay's CAD mesh is found in the recorded file and in its camera-frame copy, at poses
/// within 3 mm (at the part's centre) and 3 degrees of each other (measured when written:
/// 1.8 mm, 2.2 deg; the copy is voxelized along the camera's axes, so it is sampled anew). The
/// scan's resolution is measured within 3 % of the Astra's calibrated 570 px (563 px), so the
/// seen-through group's limit grows with its footprint: the copy's right pose shows a group of
/// 27 points, over the 18 validated on finer scans. With the limit kept as configured the copy
/// is not found, which is what the scaling is for.
#[test]
fn cad_mesh_is_found_in_the_astra_scan_as_recorded_and_in_the_camera_frame() {
    let Some(data) = data_dir() else { return };
    let config = LocateConfig::default();
    let mesh = partloc_io::read_mesh(data.join("clouds/models/relay_cad_mesh_m.ply")).unwrap();
    let model = Model::from_mesh("relay_cad_mesh_m", &mesh, &config).unwrap();
    let recorded =
        partloc_io::read_cloud(data.join("clouds/astra_scene/scene_1_base_link.pcd")).unwrap();
    let camera = base_from_camera();
    let origin = camera.translation.vector.cast::<f32>();
    let valid: Vec<Point3f> = recorded
        .points
        .iter()
        .filter(|p| (p.coords - origin).norm() > 1e-5)
        .copied()
        .collect();
    let mut in_camera = PointCloud::from_points(valid);
    in_camera.transform(&camera.inverse());

    let (a, scene) = run(&recorded, &model, &config);
    let focal = scene.resolution().unwrap().focal_px;
    assert!((focal / 570.0 - 1.0).abs() < 0.03, "focal {focal:.1} px");
    let found = a
        .found
        .expect("the recorded Astra scan: CAD mesh not found");
    assert!(
        scene.coarseness(
            (found.scene_from_model.translation.vector - scene.viewpoint.coords).norm()
        ) > 1.3
    );
    let (b, _) = run(&in_camera, &model, &config);
    let copy = b.found.expect("the camera-frame copy: CAD mesh not found");
    let centre = nalgebra::Point3::new(0.009, 0.046, 0.032);
    let (pa, pb) = (found.scene_from_model, camera * copy.scene_from_model);
    let dt = (pa * centre - pb * centre).norm();
    let dr = pa.rotation.angle_to(&pb.rotation).to_degrees();
    assert!(dt < 0.003 && dr < 3.0, "{:.2} mm, {dr:.2} deg", dt * 1e3);

    let mut fixed = config.clone();
    fixed.decision.scale_to_footprint = false;
    let (c, _) = run(&in_camera, &model, &fixed);
    assert!(
        c.found.is_none(),
        "found without the scaled group limit: the test no longer shows what it is for"
    );
}
