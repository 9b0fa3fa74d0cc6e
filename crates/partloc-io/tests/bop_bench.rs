#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Reading the shared synthetic benchmark `relay_single_v1` (written by the Python reference).

use nalgebra::Point3;
use partloc_io::bop::BopDataset;
use partloc_testdata::bench_dir;

#[test]
fn relay_single_v1_reads_with_the_documented_conventions() {
    let Some(bench) = bench_dir() else { return };
    let ds = BopDataset::open(bench.join("relay_single_v1"), "test").unwrap();
    assert_eq!(ds.models.len(), 1);
    let m = ds.model_info(1).unwrap();
    assert!((m.diameter_mm - 94.92648068340324).abs() < 1e-9);
    assert!((m.size_mm[1] - 92.05999755859375).abs() < 1e-9);
    let model = ds.read_model_m(1).unwrap();
    assert_eq!(model.triangles.len(), 1150);
    let ext = model.bounds().unwrap().extent();
    assert!((ext.y as f64 - m.size_mm[1] * 1e-3).abs() < 1e-6);
    assert_eq!(ds.scenes.len(), 1);
    let s = &ds.scenes[0];
    assert_eq!(s.images.len(), 20);
    assert_eq!(ds.targets.as_ref().unwrap().len(), 20);
    let im = &s.images[0];
    assert_eq!((im.camera.width, im.camera.height), (640, 480));
    assert_eq!(im.camera.fx, 616.5322265625);
    assert_eq!(im.camera.cy, 233.87391662597656);
    assert_eq!(im.depth_scale_mm, 0.1);
    assert!(im.camera_from_world.is_some());
    assert_eq!(im.gt.len(), 1);
    let t = im.gt[0].camera_from_model.translation.vector;
    assert!((t.x - 0.017048092189253424).abs() < 1e-12 && (t.z - 0.6685440904696376).abs() < 1e-12);
    assert_eq!(im.gt_info[0].px_count_all, 2777);
    // The depth at the projection of the model origin is near the origin's depth (the origin
    // lies inside the relay's bounding box, within a diameter of the surface).
    let depth = im.read_depth().unwrap();
    let uv = im.camera.project(&Point3::from(t)).unwrap();
    let d =
        depth.get(uv.x.round() as usize, uv.y.round() as usize) as f64 * im.depth_scale_mm * 1e-3;
    assert!(
        (d - t.z).abs() < m.diameter_m(),
        "depth {d} vs origin z {}",
        t.z
    );
    // The visible mask has px_count_visib pixels.
    let mask = partloc_io::image::read_gray(&im.mask_visib_paths[0]).unwrap();
    let n = mask.data.iter().filter(|&&v| v > 0).count();
    assert_eq!(n, im.gt_info[0].px_count_visib);
    assert!(im.rgb_path.is_some());
}
