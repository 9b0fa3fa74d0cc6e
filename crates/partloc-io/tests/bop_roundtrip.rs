#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Writing a BOP dataset and reading it back.

use nalgebra::{Translation3, UnitQuaternion};
use partloc_core::Isometry3;
use partloc_core::camera::CameraModel;
use partloc_core::image::Image;
use partloc_core::shapes::cuboid;
use partloc_io::bop::{BopDataset, BopFrame, BopGt, BopGtInfo, write_dataset};
use std::path::PathBuf;

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("partloc_bop_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn frame(scene_id: u32, im_id: u32, n_inst: usize) -> BopFrame {
    let (w, h) = (32usize, 24usize);
    let camera = CameraModel::pinhole(w as u32, h as u32, 30.5, 31.25, 15.75, 11.5);
    let depth = Image {
        width: w,
        height: h,
        data: (0..w * h).map(|i| (i * 37 % 65000) as u16).collect(),
    };
    let rgb = Image {
        width: w,
        height: h,
        data: (0..w * h).map(|i| [i as u8, (i * 3) as u8, 200]).collect(),
    };
    let mut gt = Vec::new();
    let mut gt_info = Vec::new();
    let mut masks = Vec::new();
    for k in 0..n_inst {
        gt.push(BopGt {
            obj_id: k as u32 % 2 + 1,
            camera_from_model: Isometry3::from_parts(
                Translation3::new(0.01 * k as f64, -0.02, 0.6 + 0.001 * im_id as f64),
                UnitQuaternion::from_euler_angles(0.1 * k as f64, 0.7, -2.0),
            ),
        });
        gt_info.push(BopGtInfo {
            bbox_obj: [1, 2, 10, 8],
            bbox_visib: [1, 2, 5, 8],
            px_count_all: 80,
            px_count_valid: 39,
            px_count_visib: 40,
            visib_fract: if k == 0 { 0.05 } else { 0.5 },
        });
        masks.push(Image {
            width: w,
            height: h,
            data: (0..w * h)
                .map(|i| if (i + k) % 3 == 0 { 255 } else { 0 })
                .collect(),
        });
    }
    BopFrame {
        scene_id,
        im_id,
        camera,
        depth_scale_mm: 0.1,
        camera_from_world: im_id
            .is_multiple_of(2)
            .then(|| Isometry3::translation(0.1, 0.2, 0.3)),
        depth,
        rgb: Some(rgb),
        gt,
        gt_info,
        masks_visib: masks,
    }
}

#[test]
fn dataset_round_trip() {
    let root = temp_dir("rt");
    let models = vec![
        cuboid([0.0, 0.0, 0.0], [0.03, 0.04, 0.12]),
        cuboid([-0.01, -0.01, -0.01], [0.01, 0.01, 0.01]),
    ];
    // Image ids beyond 9 check that ids sort numerically.
    let frames = vec![
        frame(0, 0, 2),
        frame(0, 1, 3),
        frame(0, 10, 1),
        frame(2, 0, 0),
    ];
    write_dataset(&root, "test", &models, &frames).unwrap();
    let ds = BopDataset::open(&root, "test").unwrap();
    assert_eq!(ds.models.len(), 2);
    let m1 = ds.model_info(1).unwrap();
    assert!((m1.diameter_mm - 130.0).abs() < 1e-3, "{}", m1.diameter_mm);
    assert!((m1.size_mm[2] - 120.0).abs() < 1e-3 && m1.min_mm[0].abs() < 1e-9);
    assert!(ds.model_path(2).ends_with("models/obj_000002.ply"));
    assert!(ds.model_path(2).is_file());
    // Models are stored in millimetres and read back in metres.
    let back = ds.read_model_m(1).unwrap();
    assert_eq!(back.triangles, models[0].triangles);
    for (a, b) in back.vertices.iter().zip(&models[0].vertices) {
        assert!((a - b).norm() < 1e-7);
    }
    let mm = partloc_io::read_mesh(ds.model_path(1)).unwrap();
    assert!((mm.bounds().unwrap().max.z - 120.0).abs() < 1e-4);
    assert_eq!(ds.scenes.len(), 2);
    assert_eq!(ds.scenes[0].scene_id, 0);
    assert_eq!(ds.scenes[1].scene_id, 2);
    let ids: Vec<u32> = ds.scenes[0].images.iter().map(|i| i.im_id).collect();
    assert_eq!(ids, vec![0, 1, 10]);
    let flat: Vec<(&BopFrame, &partloc_io::bop::BopImage)> = frames
        .iter()
        .map(|f| {
            let s = ds.scene(f.scene_id).unwrap();
            (f, s.images.iter().find(|i| i.im_id == f.im_id).unwrap())
        })
        .collect();
    for (f, im) in flat {
        assert_eq!(im.camera, f.camera);
        assert_eq!(im.depth_scale_mm, 0.1);
        assert_eq!(im.gt.len(), f.gt.len());
        for (a, b) in f.gt.iter().zip(&im.gt) {
            assert_eq!(a.obj_id, b.obj_id);
            let d = a.camera_from_model.inverse() * b.camera_from_model;
            assert!(d.translation.vector.norm() < 1e-12 && d.rotation.angle() < 1e-9);
        }
        assert_eq!(im.gt_info, f.gt_info);
        match (&f.camera_from_world, &im.camera_from_world) {
            (Some(a), Some(b)) => assert!((a.inverse() * b).translation.vector.norm() < 1e-12),
            (None, None) => {}
            other => panic!("camera_from_world mismatch {other:?}"),
        }
        assert_eq!(im.read_depth().unwrap(), f.depth);
        let rgb = partloc_io::image::read_rgb(im.rgb_path.as_ref().unwrap()).unwrap();
        assert_eq!(&rgb, f.rgb.as_ref().unwrap());
        assert_eq!(im.mask_visib_paths.len(), f.masks_visib.len());
        for (p, m) in im.mask_visib_paths.iter().zip(&f.masks_visib) {
            assert_eq!(&partloc_io::image::read_gray(p).unwrap(), m);
        }
    }
    // Targets: instance 0 of each image has visib_fract 0.05 < 0.1 and is not a target.
    let t = ds.targets.as_ref().unwrap();
    let im1: Vec<_> = t
        .iter()
        .filter(|t| t.scene_id == 0 && t.im_id == 1)
        .collect();
    // Instances 1 (obj 2) and 2 (obj 1) of image 1 count.
    assert_eq!(im1.len(), 2);
    assert!(im1.iter().all(|t| t.inst_count == 1));
    assert!(!t.iter().any(|t| t.scene_id == 0 && t.im_id == 10));
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn errors_name_the_file_and_the_key() {
    let root = temp_dir("err");
    let frames = vec![frame(0, 0, 1)];
    write_dataset(&root, "test", &[cuboid([0.0; 3], [0.01; 3])], &frames).unwrap();
    let gt_path = root.join("test/000000/scene_gt.json");
    let text = std::fs::read_to_string(&gt_path).unwrap();
    std::fs::write(&gt_path, text.replace("cam_t_m2c", "cam_t_typo")).unwrap();
    let e = BopDataset::open(&root, "test").unwrap_err().to_string();
    assert!(
        e.contains("scene_gt.json") && e.contains("0[0].cam_t_m2c") && e.contains("missing"),
        "{e}"
    );
    std::fs::write(&gt_path, "{\"0\": [ {\"obj_id\": 1,").unwrap();
    let e = BopDataset::open(&root, "test").unwrap_err().to_string();
    assert!(
        e.contains("scene_gt.json") && e.contains("invalid JSON"),
        "{e}"
    );
    std::fs::remove_dir_all(&root).unwrap();
    let e = BopDataset::open(&root, "test").unwrap_err().to_string();
    assert!(e.contains("partloc_bop_err"), "{e}");
}

#[test]
fn models_info_with_symmetries_round_trips() {
    use nalgebra::Vector3;
    use partloc_io::bop::{ContinuousSymmetry, ModelInfo, read_models_info, write_models_info};
    let root = temp_dir("sym");
    let infos = vec![
        ModelInfo {
            obj_id: 3,
            diameter_mm: 67.268,
            min_mm: [-33.5, -30.0, -20.0],
            size_mm: [67.0, 60.0, 40.0],
            symmetries_discrete: vec![],
            symmetries_continuous: vec![ContinuousSymmetry {
                axis: Vector3::z(),
                offset_mm: Vector3::new(0.0, 0.0, 1.5),
            }],
        },
        ModelInfo {
            obj_id: 12,
            diameter_mm: 10.0,
            min_mm: [0.0; 3],
            size_mm: [1.0, 2.0, 3.0],
            symmetries_discrete: vec![Isometry3::from_parts(
                Translation3::new(0.0, 0.002, 0.0),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
            )],
            symmetries_continuous: vec![],
        },
    ];
    write_models_info(&root, &infos).unwrap();
    let back = read_models_info(root.join("models/models_info.json")).unwrap();
    assert_eq!(back.len(), 2);
    assert_eq!(back[0].obj_id, 3);
    assert_eq!(back[1].obj_id, 12, "ids sort numerically");
    assert_eq!(
        back[0].symmetries_continuous,
        infos[0].symmetries_continuous
    );
    let d = back[1].symmetries_discrete[0].inverse() * infos[1].symmetries_discrete[0];
    assert!(d.translation.vector.norm() < 1e-12 && d.rotation.angle() < 1e-9);
    assert_eq!(back[0].size_mm, infos[0].size_mm);
    std::fs::remove_dir_all(&root).unwrap();
}
