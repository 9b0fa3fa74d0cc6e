//! The relay's CAD pose against template1's in the D415 x sweep, and against the scan itself.
//! For template1's own scene and the four x-sweep scenes it locates the CAD mesh and template1,
//! and prints per scene:
//! - `agree`: the CAD pose against the template pose carried through `template_from_cad`
//!   measured in template1's own scene (what `cad_and_template_poses_agree_through_the_template_frame`
//!   tests): the part's centre (mm), the angle and its rotation vector in base_link (degrees);
//! - `side`: a plane fitted to the scan's points on the relay's large side face (model +x face,
//!   92 x 64 mm, seen head-on), model-free: its angle to the CAD pose's face normal and to the
//!   template pose's (the same scan plane in template1's scene carried by the pose), and its pitch
//!   against the table;
//! - `tilt`: the model's up axis (z) about base x (roll) and base y (pitch) against the fitted
//!   table normal, for the CAD pose and the template pose carried to the CAD frame, and the same
//!   for a plane fitted to the scan's points on the relay's top face (z = 64.4 mm, 18 x 45 mm,
//!   seen at a grazing angle), with the angle from it to each pose's top face normal; the table
//!   next to the part against the fitted plane;
//! - `levers`: how well the CAD model's expected-visible surface fixes each rotation (see
//!   `rotation_levers`): the weakest is the turn about the relay's 18 mm axis (base x), which
//!   leaves the large side face in its plane;
//! - `resid`: signed point-to-plane residuals (scan minus model along the model normal, mm) of the
//!   CAD model's expected-visible points at the CAD pose, by model face (side +x, top +z, other)
//!   and inside / on the one-voxel silhouette band.
//!
//! Then the rotation between the x-sweep scenes (the part was pushed along x), CAD and template.
//!
//! `cargo run --release -p partloc-locate --example xsweep_diag -- DATA [cfg.toml]`
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};
use partloc_core::Point3f;
use partloc_core::knn::NearestNeighbors;
use partloc_locate::{LocateConfig, Model, ModelKind, Scene, locate};
use std::path::Path;

mod common;

fn angle(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.normalize()
        .dot(&b.normalize())
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

/// Normal of the least-squares plane through `pts`, and their RMS distance to it.
fn plane_fit(pts: &[Vector3<f64>]) -> (Vector3<f64>, f64) {
    let c = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
    let mut m = Matrix3::zeros();
    for p in pts {
        let d = p - c;
        m += d * d.transpose();
    }
    let e = m.symmetric_eigen();
    let i = e.eigenvalues.imin();
    (
        e.eigenvectors.column(i).into_owned(),
        (e.eigenvalues[i] / pts.len() as f64).sqrt(),
    )
}

/// Roll (about base x) and pitch (about base y) of an up vector, degrees.
fn roll_pitch(u: &Vector3<f64>) -> (f64, f64) {
    ((-u.y).atan2(u.z).to_degrees(), u.x.atan2(u.z).to_degrees())
}

/// The relay's side face x = 18 mm (model frame, 0..92 mm along y, 0..64 mm along z): scan
/// points within 3 mm of it at `pose`, more than 4 mm inside its bounding rectangle (the face is
/// the relay's profile, so the rectangle's empty corners hold no point near the plane), then
/// twice refitted to the points within 2.5 RMS of the fitted plane. Oriented along +x of the
/// pose.
fn side_face(pose: &Isometry3<f64>, dense: &[Point3f]) -> (Vector3<f64>, Vec<Vector3<f64>>) {
    face_fit(pose, dense, &Vector3::x(), |q| {
        (q.x - 0.018).abs() < 0.003 && q.y > 0.004 && q.y < 0.088 && q.z > 0.004 && q.z < 0.060
    })
}

/// The relay's top face z = 64.4 mm (x 0..18 mm, y 23.7..68.3 mm) as [`side_face`]: scan points
/// within 3 mm of it, over 3 mm inside it.
fn top_face(pose: &Isometry3<f64>, dense: &[Point3f]) -> (Vector3<f64>, Vec<Vector3<f64>>) {
    face_fit(pose, dense, &Vector3::z(), |q| {
        (q.z - 0.0644).abs() < 0.003 && q.x > 0.003 && q.x < 0.015 && q.y > 0.027 && q.y < 0.065
    })
}

/// A plane fitted to the scan points whose model-frame coordinates at `pose` pass `select`, then
/// twice to those within 2.5 RMS of it; oriented along `normal` (model frame) at the pose.
fn face_fit(
    pose: &Isometry3<f64>,
    dense: &[Point3f],
    normal: &Vector3<f64>,
    select: impl Fn(&Point3<f64>) -> bool,
) -> (Vector3<f64>, Vec<Vector3<f64>>) {
    let inv = pose.inverse();
    let mut pts: Vec<Vector3<f64>> = dense
        .iter()
        .map(|p| p.cast::<f64>())
        .filter(|p| select(&(inv * p)))
        .map(|p| p.coords)
        .collect();
    let want = pose.rotation * normal;
    let mut n = want;
    for _ in 0..3 {
        let (fit, rms) = plane_fit(&pts);
        n = if fit.dot(&want) < 0.0 { -fit } else { fit };
        let c = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
        pts.retain(|p| (p - c).dot(&n).abs() < 2.5 * rms.max(0.0005));
    }
    (n, pts)
}

/// See the module doc (`resid`).
fn residuals(
    model: &Model,
    scene: &Scene,
    tree: &partloc_cloud::KdTree,
    pose: &Isometry3<f64>,
) -> String {
    let vis = partloc_locate::visibility::visible_points(
        &model.dense_points,
        &model.dense_normals,
        pose,
        &scene.viewpoint,
        model.voxel / 3.0,
    );
    let t = pose.cast::<f32>();
    let world: Vec<Point3f> = vis.iter().map(|&i| t * model.dense_points[i]).collect();
    let dist = (pose.translation.vector - scene.viewpoint.coords).norm();
    let interior = partloc_locate::visibility::interior_of_silhouette(
        &world,
        &scene.viewpoint,
        (model.voxel / dist) as f32,
    );
    // [face][band]: (pairs, sum, sum of squares, points)
    let mut acc = [[(0usize, 0.0f64, 0.0f64, 0usize); 2]; 3];
    for (k, &i) in vis.iter().enumerate() {
        let nm = model.dense_normals[i];
        let face = if nm.x > 0.9 {
            0
        } else if nm.z > 0.9 {
            1
        } else {
            2
        };
        let a = &mut acc[face][usize::from(!interior[k])];
        a.3 += 1;
        if let Some(nb) = tree.nearest_within(&world[k], 0.0045f32 * 0.0045) {
            let r = (t.rotation * nm).dot(&(scene.dense_points[nb.index] - world[k])) as f64;
            a.0 += 1;
            a.1 += r;
            a.2 += r * r;
        }
    }
    let mut out = String::new();
    for (face, name) in ["side", "top", "other"].iter().enumerate() {
        for (band, bn) in ["in", "band"].iter().enumerate() {
            let (n, sum, sq, all) = acc[face][band];
            let n1 = n.max(1) as f64;
            out += &format!(
                " {name}/{bn} {n}/{all} {:+.2} rms {:.2};",
                sum / n1 * 1e3,
                (sq / n1).sqrt() * 1e3
            );
        }
    }
    out
}

/// How well the expected-visible surface of the CAD model at `pose` fixes each rotation: the
/// point-to-plane information matrix of those points (rows `[(p - c) x n, n]`, `c` the part's
/// centre), translation marginalised out (Schur complement), its eigenvalues as an effective lever
/// arm `sqrt(lambda / N)` (mm) with the eigenvector in base_link. A small lever is a turn
/// that moves few points along their normals: residual biases of the same size turn the pose
/// about it the most.
fn rotation_levers(model: &Model, scene: &Scene, pose: &Isometry3<f64>) -> String {
    let vis = partloc_locate::visibility::visible_points(
        &model.dense_points,
        &model.dense_normals,
        pose,
        &scene.viewpoint,
        model.voxel / 3.0,
    );
    let c = pose * Point3::new(0.009, 0.046, 0.032);
    let mut h = nalgebra::Matrix6::<f64>::zeros();
    for &i in &vis {
        let p = pose * model.dense_points[i].cast::<f64>();
        let n = pose.rotation * model.dense_normals[i].cast::<f64>();
        let a = (p - c).cross(&n);
        let j = nalgebra::Vector6::new(a.x, a.y, a.z, n.x, n.y, n.z);
        h += j * j.transpose();
    }
    let hrr = h.fixed_view::<3, 3>(0, 0).into_owned();
    let hrt = h.fixed_view::<3, 3>(0, 3).into_owned();
    let htt = h.fixed_view::<3, 3>(3, 3).into_owned();
    let schur = hrr - hrt * htt.try_inverse().unwrap() * hrt.transpose();
    let e = schur.symmetric_eigen();
    let mut order: Vec<usize> = (0..3).collect();
    order.sort_by(|&a, &b| e.eigenvalues[a].total_cmp(&e.eigenvalues[b]));
    let mut out = String::new();
    for k in order {
        // Signed so that its largest component is positive.
        let v = e.eigenvectors.column(k).into_owned();
        let v = if v[v.iamax()] < 0.0 { -v } else { v };
        out += &format!(
            " {:.1} mm about [{:.2} {:.2} {:.2}];",
            (e.eigenvalues[k] / vis.len() as f64).sqrt() * 1e3,
            v.x,
            v.y,
            v.z
        );
    }
    out
}

fn pose_of(model: &Model, scene: &Scene, config: &LocateConfig) -> Isometry3<f64> {
    let r = locate(scene, std::slice::from_ref(model), config).unwrap();
    r.found
        .as_ref()
        .or_else(|| r.best())
        .unwrap()
        .scene_from_model
}

struct Row {
    name: &'static str,
    /// Fitted table normal (up) and offset.
    table: (Vector3<f64>, f64),
    cad: Isometry3<f64>,
    tpl: Isometry3<f64>,
    side: Vector3<f64>,
    top: Vector3<f64>,
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let data = Path::new(&args[1]);
    let config = common::config_arg(args.get(2));
    let mesh = partloc_io::read_mesh(data.join("clouds/models/relay_cad_mesh_m.ply")).unwrap();
    let cad = Model::from_mesh("relay_cad", &mesh, &config).unwrap();
    let tcloud = partloc_io::ply::read_ply(data.join("clouds/d415_templates/template1.ply"))
        .unwrap()
        .cloud;
    let tpl = Model::from_cloud("template1", &tcloud, ModelKind::PartialView, &config).unwrap();
    let centre = Point3::new(0.009, 0.046, 0.032);
    let names = [
        "d415_template_scenes/scene_0",
        "d415_x_sweep/scene_0",
        "d415_x_sweep/scene_1",
        "d415_x_sweep/scene_2",
        "d415_x_sweep/scene_3",
    ];
    let mut rows: Vec<Row> = Vec::new();
    for name in names {
        let cloud =
            partloc_io::read_cloud(data.join(format!("clouds/{name}_base_link.pcd"))).unwrap();
        let s_cad = Scene::prepare(&cloud, cad.voxel, &config).unwrap();
        let s_tpl = Scene::prepare(&cloud, tpl.voxel, &config).unwrap();
        let c = pose_of(&cad, &s_cad, &config);
        let t = pose_of(&tpl, &s_tpl, &config);
        let (n, d) = s_cad.plane.unwrap();
        let (n, d) = if n.z < 0.0 { (-n, -d) } else { (n, d) };
        let (side, side_pts) = side_face(&c, &s_cad.dense_points);
        let side_points = side_pts.len();
        let (top, top_pts) = top_face(&c, &s_cad.dense_points);
        let top_points = top_pts.len();
        // The table next to the part: table-band points within 12 cm (horizontally) of its
        // centre, over 15 mm outside its footprint.
        let inv = c.inverse();
        let cc = c * centre;
        let near: Vec<Vector3<f64>> = s_cad
            .dense_points
            .iter()
            .map(|p| p.cast::<f64>())
            .filter(|p| {
                let q = inv * p;
                let outside = q.x < -0.015 || q.x > 0.033 || q.y < -0.015 || q.y > 0.107;
                (n.dot(&p.coords) + d).abs() < s_cad.plane_band
                    && (p.x - cc.x).hypot(p.y - cc.y) < 0.12
                    && outside
            })
            .map(|p| p.coords)
            .collect();
        let (ln, _) = plane_fit(&near);
        let ln = if ln.z < 0.0 { -ln } else { ln };
        let ((gr, gp), (lr, lp)) = (roll_pitch(&n), roll_pitch(&ln));
        let tree = partloc_cloud::KdTree::new(&s_cad.dense_points).unwrap();
        println!(
            "{name}: side face {side_points} scan points, top face {top_points}; table next to the part [roll {:.2} pitch {:.2}] deg off the fitted plane\n  resid:{}\n  levers:{}",
            lr - gr,
            lp - gp,
            residuals(&cad, &s_cad, &tree, &c),
            rotation_levers(&cad, &s_cad, &c)
        );
        rows.push(Row {
            name,
            table: (n, d),
            cad: c,
            tpl: t,
            side,
            top,
        });
    }
    let template_from_cad = rows[0].tpl.inverse() * rows[0].cad;
    let side0 = rows[0].side;
    let top0 = rows[0].top;
    for r in &rows {
        let n = r.table.0;
        let predicted = r.tpl * template_from_cad;
        let dt = (predicted * centre - r.cad * centre).norm();
        let rv = (r.cad.rotation * predicted.rotation.inverse()).scaled_axis() * 180.0
            / std::f64::consts::PI;
        let (nr, np) = roll_pitch(&n);
        let (cr, cp) = roll_pitch(&(r.cad.rotation * Vector3::z()));
        let (tr, tp) = roll_pitch(&(predicted.rotation * Vector3::z()));
        println!(
            "{}:\n  agree: {:.2} mm {:.2} deg, rotation vector [{:.2} {:.2} {:.2}]\n  side: CAD normal {:.2} deg off the scan's, template {:.2}; scan side face pitch {:.2} deg against the table\n  tilt [roll pitch] against the table: CAD [{:.2} {:.2}], template [{:.2} {:.2}], scan top face [{:.2} {:.2}]; top face normal off the scan's: CAD {:.2}, template {:.2}",
            r.name,
            dt * 1e3,
            predicted.rotation.angle_to(&r.cad.rotation).to_degrees(),
            rv.x,
            rv.y,
            rv.z,
            angle(&(r.cad.rotation * Vector3::x()), &r.side),
            angle(&(r.tpl.rotation * side0), &r.side),
            angle(&r.side, &n) - 90.0,
            cr - nr,
            cp - np,
            tr - nr,
            tp - np,
            roll_pitch(&r.top).0 - nr,
            roll_pitch(&r.top).1 - np,
            angle(&(r.cad.rotation * Vector3::z()), &r.top),
            angle(&(r.tpl.rotation * top0), &r.top)
        );
    }
    println!("rotation between x-sweep scenes (deg): CAD | template");
    for i in 1..rows.len() {
        for j in (i + 1)..rows.len() {
            println!(
                "  {} -> {}: {:.2} | {:.2}",
                rows[i].name,
                rows[j].name,
                rows[j]
                    .cad
                    .rotation
                    .angle_to(&rows[i].cad.rotation)
                    .to_degrees(),
                rows[j]
                    .tpl
                    .rotation
                    .angle_to(&rows[i].tpl.rotation)
                    .to_degrees()
            );
        }
    }
}
