//! Point sampling on triangle meshes (model clouds for registration).

use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};

use partloc_core::knn::{NearestNeighbors, Neighbor};
use partloc_core::{Point3f, PointCloud, TriangleMesh, Vector3f};
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;

use crate::{CloudError, KdTree};

/// Candidates per output point of the Poisson-disk sampler (Open3D's `init_factor`).
pub const POISSON_INIT_FACTOR: usize = 5;

/// Largest number of candidate points a sampler will generate.
const MAX_CANDIDATES: usize = 50_000_000;

struct Faces {
    /// Cumulative areas (f64), `cum[i]` = area of triangles `0..=i`.
    cum: Vec<f64>,
    normals: Vec<Vector3f>,
}

fn faces(mesh: &TriangleMesh) -> Result<Faces, CloudError> {
    mesh.validate().map_err(CloudError::InvalidCloud)?;
    let mut cum = Vec::with_capacity(mesh.triangles.len());
    let mut normals = Vec::with_capacity(mesh.triangles.len());
    let mut total = 0.0f64;
    for t in &mesh.triangles {
        let a = mesh.vertices[t[0] as usize].coords.cast::<f64>();
        let b = mesh.vertices[t[1] as usize].coords.cast::<f64>();
        let c = mesh.vertices[t[2] as usize].coords.cast::<f64>();
        let cr = (b - a).cross(&(c - a));
        let len = cr.norm();
        // Non-finite vertices make a triangle unsampleable rather than poisoning the sum.
        let area = if len.is_finite() { 0.5 * len } else { 0.0 };
        total += area;
        cum.push(total);
        normals.push(if len > 0.0 && len.is_finite() {
            (cr / len).cast::<f32>()
        } else {
            Vector3f::zeros()
        });
    }
    Ok(Faces { cum, normals })
}

fn total_area(f: &Faces) -> f64 {
    f.cum.last().copied().unwrap_or(0.0)
}

/// `n` points uniformly distributed over the surface (area-weighted triangle choice, uniform
/// barycentric coordinates by reflection of the unit square), each with the unit normal of its
/// triangle (counter-clockwise winding = outward, the mesh convention). Deterministic for a
/// seed (`rand_pcg::Pcg64`). Same distribution as Open3D `sample_points_uniformly` (whose
/// default also attaches the triangle normal when the mesh has no vertex normals).
///
/// Errors for a mesh with out-of-range indices; an empty or zero-area mesh gives an empty cloud.
pub fn sample_mesh_uniform(
    mesh: &TriangleMesh,
    n: usize,
    seed: u64,
) -> Result<PointCloud, CloudError> {
    if n > MAX_CANDIDATES {
        return Err(CloudError::InvalidParameter {
            name: "n",
            value: n.to_string(),
            reason: "too many points requested",
        });
    }
    let f = faces(mesh)?;
    let total = total_area(&f);
    if !(total.is_finite() && total > 0.0) {
        let mut c = PointCloud::from_points(Vec::new());
        c.normals = Some(Vec::new());
        return Ok(c);
    }
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let mut points = Vec::with_capacity(n);
    let mut normals = Vec::with_capacity(n);
    let last = f.cum.len() - 1;
    for _ in 0..n {
        let r = rng.random::<f64>() * total;
        // First triangle whose cumulative area exceeds r (zero-area ones never qualify).
        let t = f.cum.partition_point(|&c| c <= r).min(last);
        let tri = mesh.triangles[t];
        let a = mesh.vertices[tri[0] as usize].coords.cast::<f64>();
        let b = mesh.vertices[tri[1] as usize].coords.cast::<f64>();
        let c = mesh.vertices[tri[2] as usize].coords.cast::<f64>();
        let mut u = rng.random::<f64>();
        let mut v = rng.random::<f64>();
        if u + v > 1.0 {
            u = 1.0 - u;
            v = 1.0 - v;
        }
        let p = a + (b - a) * u + (c - a) * v;
        points.push(Point3f::from(p.cast::<f32>()));
        normals.push(f.normals[t]);
    }
    let mut cloud = PointCloud::from_points(points);
    cloud.normals = Some(normals);
    Ok(cloud)
}

/// Max-heap entry of the sample elimination: larger weight first, then smaller index.
#[derive(Debug, Clone, Copy)]
struct HeapItem {
    weight: f64,
    index: u32,
}

impl PartialEq for HeapItem {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for HeapItem {}
impl PartialOrd for HeapItem {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for HeapItem {
    fn cmp(&self, other: &Self) -> Ordering {
        self.weight
            .total_cmp(&other.weight)
            .then(other.index.cmp(&self.index))
    }
}

/// `n` well-spread points on the surface by weighted sample elimination (C. Yuksel, "Sample
/// Elimination for Generating Poisson Disk Sample Sets", Eurographics 2015), as Open3D
/// `sample_points_poisson_disk`: [`POISSON_INIT_FACTOR`]` * n` uniform candidates
/// ([`sample_mesh_uniform`]), weights `w_ij = (1 - d_ij / (2 r_max))^8` over the neighbours
/// within `2 r_max = 2 sqrt(A / (2 sqrt(3) n))` (the hexagonal-packing spacing of `n` points)
/// and distances clamped below at `2 r_min = 2 r_max * 0.65 * (1 - (1/factor)^1.5)`; the
/// candidate of largest total weight is removed (ties: the lower index) and its neighbours'
/// weights updated, until `n` remain. Output in candidate order, with triangle normals. Deterministic for a seed.
pub fn sample_mesh_poisson_disk(
    mesh: &TriangleMesh,
    n: usize,
    seed: u64,
) -> Result<PointCloud, CloudError> {
    let candidates = sample_mesh_uniform(mesh, n.saturating_mul(POISSON_INIT_FACTOR), seed)?;
    if candidates.len() <= n {
        return Ok(candidates);
    }
    let area = total_area(&faces(mesh)?);
    // Yuksel's 2 r_max: the spacing of a hexagonal packing of n points on the area.
    let d_max = 2.0 * ((area / n as f64) / (2.0 * 3f64.sqrt())).sqrt();
    let ratio = n as f64 / candidates.len() as f64;
    let d_min = d_max * 0.65 * (1.0 - ratio.powf(1.5));
    let search = d_max as f32;
    let weight = |d2: f32| -> f64 {
        let d = (d2 as f64).sqrt().max(d_min).min(d_max);
        (1.0 - d / d_max).powi(8)
    };
    let pts = &candidates.points;
    let tree = KdTree::new(pts)?;
    let mut weights: Vec<f64> = pts
        .par_iter()
        .enumerate()
        .with_min_len(1024)
        .map_init(Vec::<Neighbor>::new, |buf, (i, p)| {
            tree.within_radius(p, search, buf);
            buf.iter()
                .filter(|nb| nb.index != i)
                .map(|nb| weight(nb.dist2))
                .sum()
        })
        .collect();
    let mut heap: BinaryHeap<HeapItem> = weights
        .iter()
        .enumerate()
        .map(|(i, &w)| HeapItem {
            weight: w,
            index: i as u32,
        })
        .collect();
    let mut alive = vec![true; pts.len()];
    let mut remaining = pts.len();
    let mut buf = Vec::new();
    while remaining > n {
        let Some(top) = heap.pop() else { break };
        let i = top.index as usize;
        // Lazy deletion: skip stale entries.
        if !alive[i] || top.weight.to_bits() != weights[i].to_bits() {
            continue;
        }
        alive[i] = false;
        remaining -= 1;
        tree.within_radius(&pts[i], search, &mut buf);
        for nb in &buf {
            let j = nb.index;
            if j != i && alive[j] {
                weights[j] -= weight(nb.dist2);
                heap.push(HeapItem {
                    weight: weights[j],
                    index: j as u32,
                });
            }
        }
    }
    let kept: Vec<usize> = (0..pts.len()).filter(|&i| alive[i]).collect();
    Ok(candidates.select(&kept))
}

/// Points on the surface no closer than `spacing` to each other, spread densely: about
/// [`POISSON_INIT_FACTOR`] times the hexagonal-packing count `A / (sqrt(3)/2 spacing^2)` of
/// uniform candidates are generated ([`sample_mesh_uniform`]), then accepted greedily in their
/// random order when no accepted point lies within `spacing` (deterministic dart throwing on a
/// hash grid). The resulting mean nearest-neighbour spacing is about `1.1 - 1.3 x spacing`.
///
/// For a model cloud whose density matches a voxel-downsampled scene one can also sample
/// densely with [`sample_mesh_uniform`] and run [`crate::filter::voxel_downsample`] with the
/// scene's voxel size. Deterministic for a seed; triangle normals attached.
pub fn sample_mesh_with_spacing(
    mesh: &TriangleMesh,
    spacing: f64,
    seed: u64,
) -> Result<PointCloud, CloudError> {
    if !(spacing.is_finite() && spacing > 0.0) {
        return Err(CloudError::InvalidParameter {
            name: "spacing",
            value: spacing.to_string(),
            reason: "must be positive and finite",
        });
    }
    let area = total_area(&faces(mesh)?);
    let expected = area / (3f64.sqrt() / 2.0 * spacing * spacing);
    let wanted = (expected * POISSON_INIT_FACTOR as f64).ceil();
    if wanted > MAX_CANDIDATES as f64 {
        return Err(CloudError::InvalidParameter {
            name: "spacing",
            value: spacing.to_string(),
            reason: "too small for the mesh area (too many candidates)",
        });
    }
    let candidates = sample_mesh_uniform(mesh, wanted as usize, seed)?;
    let s2 = (spacing * spacing) as f32;
    let cell = |p: &Point3f| -> [i64; 3] {
        [
            (p.x as f64 / spacing).floor() as i64,
            (p.y as f64 / spacing).floor() as i64,
            (p.z as f64 / spacing).floor() as i64,
        ]
    };
    let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
    let mut kept: Vec<usize> = Vec::new();
    for (i, p) in candidates.points.iter().enumerate() {
        let c = cell(p);
        let mut free = true;
        'search: for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(v) = grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) {
                        for &j in v {
                            if (candidates.points[j as usize] - p).norm_squared() < s2 {
                                free = false;
                                break 'search;
                            }
                        }
                    }
                }
            }
        }
        if free {
            grid.entry(c).or_default().push(i as u32);
            kept.push(i);
        }
    }
    Ok(candidates.select(&kept))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Axis-aligned box mesh with outward counter-clockwise triangles.
    fn box_mesh(sx: f32, sy: f32, sz: f32) -> TriangleMesh {
        let v = |x: f32, y: f32, z: f32| Point3f::new(x * sx, y * sy, z * sz);
        let vertices = vec![
            v(0.0, 0.0, 0.0),
            v(1.0, 0.0, 0.0),
            v(1.0, 1.0, 0.0),
            v(0.0, 1.0, 0.0),
            v(0.0, 0.0, 1.0),
            v(1.0, 0.0, 1.0),
            v(1.0, 1.0, 1.0),
            v(0.0, 1.0, 1.0),
        ];
        let triangles = vec![
            [0, 2, 1],
            [0, 3, 2], // bottom (-z)
            [4, 5, 6],
            [4, 6, 7], // top (+z)
            [0, 1, 5],
            [0, 5, 4], // -y
            [2, 3, 7],
            [2, 7, 6], // +y
            [1, 2, 6],
            [1, 6, 5], // +x
            [0, 4, 7],
            [0, 7, 3], // -x
        ];
        TriangleMesh {
            vertices,
            triangles,
        }
    }

    #[test]
    fn uniform_is_area_weighted_with_outward_normals() {
        // 0.018 x 0.092 x 0.064 box (the relay's size); faces' shares follow their areas.
        let mesh = box_mesh(0.018, 0.092, 0.064);
        let n = 60_000;
        let c = sample_mesh_uniform(&mesh, n, 3).unwrap();
        assert_eq!(c.len(), n);
        let ns = c.normals.as_ref().unwrap();
        let centre = Vector3f::new(0.009, 0.046, 0.032);
        let mut top = 0usize;
        for (p, nrm) in c.points.iter().zip(ns) {
            assert!((nrm.norm() - 1.0).abs() < 1e-6);
            // Outward: the normal points away from the box centre.
            assert!(nrm.dot(&(p.coords - centre)) > 0.0);
            if nrm.z > 0.5 {
                top += 1;
                assert!((p.z - 0.064).abs() < 1e-7);
            }
        }
        let area = mesh.area();
        let share = (0.018 * 0.092) / area;
        let expect = share * n as f64;
        // Binomial standard deviation ~ 40; 5 sigma.
        let sd = (n as f64 * share * (1.0 - share)).sqrt();
        assert!((top as f64 - expect).abs() < 5.0 * sd, "{top} vs {expect}");
        assert_eq!(c, sample_mesh_uniform(&mesh, n, 3).unwrap());
        assert_ne!(c, sample_mesh_uniform(&mesh, n, 4).unwrap());
    }

    #[test]
    fn invalid_and_empty_meshes() {
        let mut m = box_mesh(1.0, 1.0, 1.0);
        m.triangles.push([0, 1, 99]);
        assert!(sample_mesh_uniform(&m, 10, 0).is_err());
        let empty = TriangleMesh::default();
        assert_eq!(sample_mesh_uniform(&empty, 10, 0).unwrap().len(), 0);
        assert!(sample_mesh_with_spacing(&box_mesh(1.0, 1.0, 1.0), 0.0, 0).is_err());
    }

    fn nn_distances(c: &PointCloud) -> Vec<f32> {
        let tree = KdTree::new(&c.points).unwrap();
        let mut buf = vec![];
        c.points
            .iter()
            .map(|p| {
                tree.knn(p, 2, &mut buf);
                buf[1].dist2.sqrt()
            })
            .collect()
    }

    #[test]
    fn poisson_disk_is_better_spread_than_uniform() {
        let mesh = box_mesh(0.018, 0.092, 0.064);
        let n = 2000;
        let pd = sample_mesh_poisson_disk(&mesh, n, 1).unwrap();
        assert_eq!(pd.len(), n);
        assert_eq!(pd.normals.as_ref().unwrap().len(), n);
        let un = sample_mesh_uniform(&mesh, n, 1).unwrap();
        let dp = nn_distances(&pd);
        let du = nn_distances(&un);
        let min = |v: &[f32]| v.iter().copied().fold(f32::INFINITY, f32::min);
        let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
        // Yuksel's elimination keeps samples more than half the hexagonal-packing spacing
        // (`r_max` here, ~3.2 mm) apart, while uniform sampling has near-coincident pairs.
        let area = mesh.area();
        let r_max = 2.0 * ((area / n as f64) / (2.0 * 3f64.sqrt())).sqrt();
        assert!(
            min(&dp) as f64 > 0.5 * r_max,
            "min {} r_max {r_max}",
            min(&dp)
        );
        assert!(min(&du) < min(&dp) / 4.0);
        assert!(mean(&dp) > mean(&du));
        assert_eq!(pd, sample_mesh_poisson_disk(&mesh, n, 1).unwrap());
    }

    #[test]
    fn spacing_respected_and_dense() {
        let mesh = box_mesh(0.018, 0.092, 0.064);
        let s = 0.004;
        let c = sample_mesh_with_spacing(&mesh, s, 5).unwrap();
        let d = nn_distances(&c);
        assert!(d.iter().all(|&x| x >= s as f32 * (1.0 - 1e-5)));
        let mean = d.iter().sum::<f32>() / d.len() as f32;
        assert!(mean < 1.5 * s as f32, "mean {mean}");
        // Roughly one point per spacing-sized disc: between 40 % and 100 % of hex packing.
        let hex = mesh.area() / (3f64.sqrt() / 2.0 * s * s);
        assert!(
            (c.len() as f64) > 0.4 * hex && (c.len() as f64) < hex,
            "{}",
            c.len()
        );
        assert_eq!(c, sample_mesh_with_spacing(&mesh, s, 5).unwrap());
    }
}
