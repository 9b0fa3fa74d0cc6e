//! Point filters: crop box (pass-through), removal of a sentinel point, voxel-grid
//! down-sampling, statistical and radius outlier removal.

use nalgebra::Vector3;
use partloc_core::knn::NearestNeighbors;
use partloc_core::{Point3f, PointCloud, Vector3f};
use rayon::prelude::*;

use crate::CloudError;
use crate::batch::{BatchNeighbors, Search};

/// Points per parallel work item of the per-point passes (fixed, so results never depend on
/// the thread count).
pub(crate) const CHUNK: usize = 8192;

#[inline]
fn finite(p: &Point3f) -> bool {
    p.x.is_finite() && p.y.is_finite() && p.z.is_finite()
}

/// `cloud.select(indices)` that never panics: attributes whose length does not match the
/// points (an invalid cloud) are dropped instead of indexed.
pub(crate) fn select_valid(cloud: &PointCloud, indices: &[usize]) -> PointCloud {
    let n = cloud.len();
    if cloud.validate().is_ok() {
        return cloud.select(indices);
    }
    let mut c = PointCloud::from_points(cloud.points.clone());
    c.normals = cloud.normals.clone().filter(|v| v.len() == n);
    c.colors = cloud.colors.clone().filter(|v| v.len() == n);
    c.intensity = cloud.intensity.clone().filter(|v| v.len() == n);
    c.select(indices)
}

/// Indices (ascending) of the points for which `keep` is true, computed in parallel chunks.
fn indices_where(points: &[Point3f], keep: impl Fn(&Point3f) -> bool + Sync) -> Vec<usize> {
    let parts: Vec<Vec<usize>> = points
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(c, chunk)| {
            let base = c * CHUNK;
            chunk
                .iter()
                .enumerate()
                .filter(|(_, p)| keep(p))
                .map(|(i, _)| base + i)
                .collect()
        })
        .collect();
    let mut out = Vec::with_capacity(parts.iter().map(Vec::len).sum());
    for p in parts {
        out.extend_from_slice(&p);
    }
    out
}

/// Indices (ascending) of the finite points inside the box `min <= p <= max` (inclusive on
/// every axis).
///
/// Same result as PCL's `PassThrough` chained on x, y and z (limits inclusive, NaN removed) and
/// as Open3D's `crop(AxisAlignedBoundingBox)`, which is also inclusive.
pub fn crop_box_indices(cloud: &PointCloud, min: Point3f, max: Point3f) -> Vec<usize> {
    indices_where(&cloud.points, |p| {
        // NaN fails every comparison, so non-finite points are dropped here too (an infinite
        // coordinate can only pass with an infinite limit; `finite` guards that case).
        p.x >= min.x
            && p.x <= max.x
            && p.y >= min.y
            && p.y <= max.y
            && p.z >= min.z
            && p.z <= max.z
            && finite(p)
    })
}

/// The finite points inside the inclusive box `[min, max]`, attributes kept, original order
/// kept; the result is unorganized. See [`crop_box_indices`]. (An attribute whose length
/// does not match the points is dropped rather than trusted.)
pub fn crop_box(cloud: &PointCloud, min: Point3f, max: Point3f) -> PointCloud {
    select_valid(cloud, &crop_box_indices(cloud, min, max))
}

/// Indices (ascending) of the finite points farther than `tolerance` from `p`.
pub fn remove_points_at_indices(cloud: &PointCloud, p: Point3f, tolerance: f32) -> Vec<usize> {
    let tol2 = tolerance * tolerance;
    indices_where(&cloud.points, |q| {
        finite(q) && (q - p).norm_squared() > tol2
    })
}

/// Drops every point within `tolerance` (inclusive, metres) of `p`, and non-finite points.
///
/// Used for the D415 recordings whose invalid pixels were stored as (0, 0, 0) in the camera
/// frame and so all sit exactly at the camera origin in the base frame. PCL and Open3D have no
/// direct equivalent (they rely on NaN); `tolerance = 0` removes exact copies only.
pub fn remove_points_at(cloud: &PointCloud, p: Point3f, tolerance: f32) -> PointCloud {
    select_valid(cloud, &remove_points_at_indices(cloud, p, tolerance))
}

/// Per-axis voxel index bit widths packed into one `u64` key, x most significant, so that
/// sorting the keys sorts voxels lexicographically by (ix, iy, iz).
#[derive(Debug, Clone, Copy)]
struct KeyLayout {
    shift_x: u32,
    shift_y: u32,
}

/// The voxel grid over points bounded by `min` and `max`, with Open3D's origin: `min_bound`
/// (half a voxel below `min`), the extent above it, the largest voxel index per axis, and the
/// bits each axis takes in a packed key (x, y, z). Errors when the indices or the packed key do
/// not fit in 64 bits.
struct GridLayout {
    min_bound: Vector3<f64>,
    extent: Vector3<f64>,
    max_index: Vector3<f64>,
    bits: [u32; 3],
}

impl GridLayout {
    fn new(min: &Point3f, max: &Point3f, voxel_size: f64) -> Result<Self, CloudError> {
        let min_bound = min.coords.cast::<f64>() - Vector3::repeat(voxel_size * 0.5);
        let extent = max.coords.cast::<f64>() - min_bound;
        let max_index = extent.map(|e| (e / voxel_size).floor().max(0.0));
        if max_index.max() >= (1u64 << 62) as f64 {
            return Err(CloudError::InvalidParameter {
                name: "voxel_size",
                value: voxel_size.to_string(),
                reason: "too small for the extent of the cloud",
            });
        }
        let bits = [0, 1, 2].map(|k| crate::radix::bits_for(max_index[k] as u64));
        if bits.iter().sum::<u32>() > 64 {
            return Err(CloudError::InvalidParameter {
                name: "voxel_size",
                value: voxel_size.to_string(),
                reason: "too small for the extent of the cloud (voxel key exceeds 64 bits)",
            });
        }
        Ok(GridLayout {
            min_bound,
            extent,
            max_index,
            bits,
        })
    }
}

/// Voxel-grid down-sampling with Open3D `voxel_down_sample` semantics.
///
/// - Grid origin `min_bound = min(finite points) - voxel_size / 2`; the voxel of `p` is
///   `floor((p - min_bound) / voxel_size)`, computed in `f64` (as Open3D does on its `f64`
///   points).
/// - Each occupied voxel gives one point: the centroid (accumulated in `f64`) of its points.
/// - Normals (if present) are averaged and then normalised (a zero average stays zero);
///   colours are averaged and rounded to the nearest integer; intensities averaged.
/// - Output order is deterministic: voxels sorted by (ix, iy, iz). Open3D's order follows its
///   hash map and is unspecified; this is the only difference. PCL's `VoxelGrid` differs in
///   its grid origin (voxel boundaries at multiples of the leaf size).
/// - Non-finite points are ignored. The result is unorganized.
///
/// Errors when `voxel_size` is not positive and finite, or so small that the voxel indices of
/// the cloud's extent do not fit in 64 bits (Open3D errors similarly beyond `i32` indices).
///
/// Implementation: runs of consecutive points in one voxel are sorted by voxel (stable radix
/// sort of the key bits only), not the points themselves; the voxel indices come from `f32`
/// lanes with a proven error margin and from the `f64` division next to voxel boundaries.
/// The output is bit-identical to the straightforward point sort (tested against it); on
/// the 257k valid points of the D415 scene at 4.2 mm it is about 3 times faster (2.6-3.5x in
/// five runs of `cargo bench -p partloc-cloud --bench cloud -- voxel_4_2mm_valid` on a loaded
/// 2-core machine).
pub fn voxel_downsample(cloud: &PointCloud, voxel_size: f64) -> Result<PointCloud, CloudError> {
    if !(voxel_size.is_finite() && voxel_size > 0.0) {
        return Err(CloudError::InvalidParameter {
            name: "voxel_size",
            value: voxel_size.to_string(),
            reason: "must be positive and finite",
        });
    }
    cloud.validate().map_err(CloudError::InvalidCloud)?;
    let Some((min, max)) = finite_bounds(&cloud.points) else {
        return Ok(PointCloud::from_points(Vec::new()));
    };
    let GridLayout {
        min_bound,
        extent,
        max_index,
        bits: [bx, by, bz],
    } = GridLayout::new(&min, &max, voxel_size)?;
    let grid = Grid {
        min_bound,
        axis: AxisIndex::new(voxel_size),
        shift_x: by + bz,
        shift_y: bz,
        approx: Approx32::new(min_bound, extent, max_index, voxel_size),
    };
    let key_bits = bx + by + bz;
    let runs = if key_bits + crate::radix::bits_for(cloud.len() as u64) <= 64 {
        sorted_runs_packed(&cloud.points, &grid, key_bits)
    } else {
        sorted_runs_pairs(&cloud.points, &grid)
    };
    Ok(voxel_means(cloud, &runs))
}

/// The voxel grid: origin, index along an axis, and the bit layout of the voxel key (x most
/// significant, so that sorting the keys sorts voxels by (ix, iy, iz)).
struct Grid {
    min_bound: Vector3<f64>,
    axis: AxisIndex,
    shift_x: u32,
    shift_y: u32,
    approx: Option<Approx32>,
}

impl Grid {
    /// Voxel key of a finite point: `floor((p - min_bound) / voxel_size)` per axis, the
    /// subtraction and quotient in `f64` as in Open3D (the quotient is >= 0.5).
    #[inline]
    fn key(&self, p: &Point3f) -> u64 {
        let ix = self.axis.of(p.x as f64 - self.min_bound.x);
        let iy = self.axis.of(p.y as f64 - self.min_bound.y);
        let iz = self.axis.of(p.z as f64 - self.min_bound.z);
        (ix << self.shift_x) | (iy << self.shift_y) | iz
    }

    /// `keys[i]` = the key of `chunk[i]`, [`NO_VOXEL`] for a non-finite point. Blocks of four
    /// points go through [`Approx32`] (twelve `f32` lanes, vectorised by the compiler) and
    /// fall back to [`Grid::key`] when any lane is too close to a voxel boundary (or not
    /// finite).
    fn keys_of(&self, chunk: &[Point3f], keys: &mut [u64]) {
        let exact = |p: &Point3f| if finite(p) { self.key(p) } else { NO_VOXEL };
        let Some(a) = &self.approx else {
            for (k, p) in keys.iter_mut().zip(chunk) {
                *k = exact(p);
            }
            return;
        };
        let mut blocks = chunk.chunks_exact(4);
        let mut out = keys.chunks_exact_mut(4);
        for (b, o) in (&mut blocks).zip(&mut out) {
            // Three groups of four lanes (lane j of the twelve holds coordinate j % 3), built
            // group by group: the compiler then loads each as one vector, where a twelve-lane
            // array built field by field stalls on store forwarding (measured: 1.9 -> 1.5 ms
            // for this pass on the D415 scene, one thread).
            let (p0, p1, p2, p3) = (&b[0], &b[1], &b[2], &b[3]);
            let groups = [
                [p0.x, p0.y, p0.z, p1.x],
                [p1.y, p1.z, p2.x, p2.y],
                [p2.z, p3.x, p3.y, p3.z],
            ];
            let mut index = [0u32; 12];
            let mut clear = true;
            for (g, lanes) in groups.iter().enumerate() {
                for l in 0..4 {
                    let j = 4 * g + l;
                    let q = (lanes[l] - a.origin[j]) * a.inverse[j];
                    // floor(q) for 0 <= q < 2^22 without a (saturating, slow) conversion:
                    // adding 2^23 rounds to an integer, one less if that rounded up; its bits
                    // are the integer. Exact steps; a NaN or infinite q fails the tests below.
                    let mut r = (q + MAGIC) - MAGIC;
                    if r > q {
                        r -= 1.0;
                    }
                    let frac = q - r;
                    index[j] = (r + MAGIC).to_bits().wrapping_sub(MAGIC.to_bits());
                    clear &= (frac >= a.margin[j]) & (frac + a.margin[j] < 1.0);
                }
            }
            if clear {
                for (i, k) in o.iter_mut().enumerate() {
                    let [ix, iy, iz] = [0, 1, 2].map(|c| index[3 * i + c] as u64);
                    *k = (ix << self.shift_x) | (iy << self.shift_y) | iz;
                }
            } else {
                for (k, p) in o.iter_mut().zip(b) {
                    *k = exact(p);
                }
            }
        }
        for (k, p) in out.into_remainder().iter_mut().zip(blocks.remainder()) {
            *k = exact(p);
        }
    }
}

/// The coordinates of four points in memory order (lane `j` holds coordinate `j % 3`).
#[inline]
fn block_lanes(b: &[Point3f]) -> [f32; 12] {
    let (p, q, r, s) = (&b[0], &b[1], &b[2], &b[3]);
    [p.x, p.y, p.z, q.x, q.y, q.z, r.x, r.y, r.z, s.x, s.y, s.z]
}

/// 2^23: `x + MAGIC` holds the integer nearest to `x` (0 <= x < 2^22) in its mantissa bits.
const MAGIC: f32 = 8_388_608.0;

/// Voxel indices in `f32` with a proven error margin, for grids small enough (indices below
/// 2^22) and voxels not too fine for `f32` coordinates.
///
/// With `t = (p - min_bound) / voxel` (real numbers), the `f64` index quotient `Q` used by
/// Open3D and [`Grid::key`] is within `|t| 2^-51` of `t`. In `f32`, `q = (p - o) * w` with
/// `o = min_bound as f32` (off by at most `|min_bound| 2^-24`), the subtraction rounded
/// (`|p - o| 2^-24`), `w = 1 / voxel` rounded and the product rounded (`2^-24` relative
/// each), so `|q - Q| <= (M + D) / voxel 2^-23.9 + D / voxel 2^-22.9` with `M = |min_bound|`
/// and `D` the extent on that axis. `margin` is twice that bound (plus 2^-20): where the
/// fraction of `q` is at least `margin` from 0 and from 1, `floor(q) = floor(Q)`.
#[derive(Debug, Clone, Copy)]
struct Approx32 {
    origin: [f32; 12],
    inverse: [f32; 12],
    margin: [f32; 12],
}

impl Approx32 {
    fn new(
        min_bound: Vector3<f64>,
        extent: Vector3<f64>,
        max_index: Vector3<f64>,
        voxel_size: f64,
    ) -> Option<Self> {
        let inverse = (1.0 / voxel_size) as f32;
        if !(inverse.is_normal() && max_index.max() < (1u64 << 22) as f64) {
            return None;
        }
        let mut origin = [0f32; 3];
        let mut margin = [0f32; 3];
        for k in 0..3 {
            origin[k] = min_bound[k] as f32;
            let m = min_bound[k].abs() / voxel_size;
            let d = extent[k] / voxel_size;
            let bound = (m + d) * (-23.9f64).exp2() + d * (-22.9f64).exp2();
            margin[k] = ((2.0 * bound + (-20f64).exp2()) * (1.0 + (-10f64).exp2())) as f32;
            if !(origin[k].is_finite() && margin[k] < 0.05) {
                return None;
            }
        }
        Some(Approx32 {
            origin: std::array::from_fn(|j| origin[j % 3]),
            inverse: [inverse; 12],
            margin: std::array::from_fn(|j| margin[j % 3]),
        })
    }
}

/// `floor(d / voxel_size)` for `d >= 0` exactly as the `f64` division rounds it, mostly
/// without dividing: `q = d * (1 / voxel_size)` is within 3 units of 2^-53 (relative) of the
/// rounded quotient (the rounding of the inverse, of the product and of the quotient itself),
/// so when `q` is at least `m = q 2^-49` (16 such units) away from both integers around it,
/// its floor is the quotient's. Otherwise (a quotient within ~2e-15 relative of a voxel
/// boundary) it divides. An inverse that is not a normal number always divides.
#[derive(Debug, Clone, Copy)]
struct AxisIndex {
    voxel_size: f64,
    inverse: f64,
    fast: bool,
}

impl AxisIndex {
    fn new(voxel_size: f64) -> Self {
        let inverse = 1.0 / voxel_size;
        AxisIndex {
            voxel_size,
            inverse,
            fast: inverse.is_normal(),
        }
    }

    /// Voxel index along one axis of `d = p - min_bound` (>= 0, with a quotient below 2^62,
    /// which the caller checks); truncation is the floor there.
    #[inline]
    fn of(&self, d: f64) -> u64 {
        if self.fast {
            let q = d * self.inverse;
            let k = q as i64;
            // Exact (Sterbenz: k = floor(q) >= q / 2 for q >= 1; k = 0 below).
            let frac = q - k as f64;
            let margin = q * (1.0 / (1u64 << 49) as f64);
            if frac >= margin && frac + margin < 1.0 {
                return k as u64;
            }
        }
        (d / self.voxel_size) as u64
    }
}

/// Consecutive points in one voxel, sorted by voxel: `voxel_starts[v]..voxel_starts[v + 1]`
/// are the runs of voxel `v` (voxels ascending by key), each `start..end` a range of point
/// indices, runs of a voxel in ascending order.
///
/// Sorting runs instead of points, stably by voxel, keeps every voxel's points in ascending
/// index order, so sums over them add the same values in the same order as a point-by-point
/// pass. 71 % of the D415 points continue the run of their predecessor (the cloud is stored
/// row by row), so there are 3.4 times fewer runs than points there.
struct VoxelRuns {
    runs: Vec<std::ops::Range<usize>>,
    voxel_starts: Vec<usize>,
}

/// Key of the non-finite points in [`sorted_runs_packed`]: valid keys are below 2^63 there.
const NO_VOXEL: u64 = u64::MAX;

/// [`VoxelRuns`] when a voxel key and a point index fit in one `u64` together: per chunk
/// (in parallel) the key of every point, then its runs found without branches; then a
/// stable radix sort of (key, run) on the key bits alone.
fn sorted_runs_packed(points: &[Point3f], grid: &Grid, key_bits: u32) -> VoxelRuns {
    // Every point is in exactly one run (non-finite points in runs of `NO_VOXEL`), so the
    // runs of all chunks tile `0..n` and a run ends where the next one starts.
    let chunk_runs: Vec<(Vec<u64>, Vec<usize>)> = points
        .par_chunks(CHUNK)
        .enumerate()
        .map_init(
            || (Vec::new(), Vec::new(), Vec::new()),
            |(keys, run_keys, run_starts), (c, chunk)| {
                // Scratch buffers reused by the chunks of one worker (their contents never
                // outlive a chunk, so results do not depend on the split).
                let base = c * CHUNK;
                keys.resize(chunk.len(), 0u64);
                run_keys.resize(chunk.len() + 1, 0u64);
                run_starts.resize(chunk.len() + 1, 0usize);
                grid.keys_of(chunk, &mut keys[..chunk.len()]);
                let mut runs = 0usize;
                let mut previous = keys.first().map_or(0, |&k| !k);
                for (i, &k) in keys[..chunk.len()].iter().enumerate() {
                    // Written every time, kept (`runs` advanced) only where a run starts.
                    run_keys[runs] = k;
                    run_starts[runs] = base + i;
                    runs += usize::from(k != previous);
                    previous = k;
                }
                (run_keys[..runs].to_vec(), run_starts[..runs].to_vec())
            },
        )
        .collect();
    let total: usize = chunk_runs.iter().map(|(k, _)| k.len()).sum();
    let run_bits = crate::radix::bits_for(total as u64);
    let mut starts: Vec<usize> = Vec::with_capacity(total + 1);
    let mut packed: Vec<u64> = Vec::with_capacity(total);
    for (keys, run_starts) in &chunk_runs {
        for (&k, &s) in keys.iter().zip(run_starts) {
            if k != NO_VOXEL {
                packed.push((k << run_bits) | starts.len() as u64);
            }
            starts.push(s);
        }
    }
    starts.push(points.len());
    drop(chunk_runs);
    // The run ids in the low bits are ascending, so a stable sort of the key bits is the
    // sort by (key, run).
    crate::radix::radix_sort_u64_bits(&mut packed, run_bits, run_bits + key_bits);
    let mask = (1u64 << run_bits) - 1;
    // Voxel boundaries (key changes) and the runs' point ranges, both in parallel.
    let parts: Vec<Vec<usize>> = packed
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(c, chunk)| {
            let base = c * CHUNK;
            let mut previous = (base > 0).then(|| packed[base - 1] >> run_bits);
            let mut firsts = Vec::new();
            for (i, &kr) in chunk.iter().enumerate() {
                let key = kr >> run_bits;
                if previous != Some(key) {
                    firsts.push(base + i);
                    previous = Some(key);
                }
            }
            firsts
        })
        .collect();
    let mut voxel_starts = Vec::with_capacity(parts.iter().map(Vec::len).sum::<usize>() + 1);
    for p in parts {
        voxel_starts.extend_from_slice(&p);
    }
    voxel_starts.push(packed.len());
    let runs: Vec<std::ops::Range<usize>> = packed
        .par_iter()
        .with_min_len(CHUNK)
        .map(|&kr| {
            let r = (kr & mask) as usize;
            starts[r]..starts[r + 1]
        })
        .collect();
    VoxelRuns { runs, voxel_starts }
}

/// [`VoxelRuns`] for any key width (keys of up to 64 bits next to large clouds): runs of the
/// finite points per chunk, then a comparison sort of the unique (key, run) pairs.
fn sorted_runs_pairs(points: &[Point3f], grid: &Grid) -> VoxelRuns {
    let chunk_runs: Vec<Vec<(u64, std::ops::Range<usize>)>> = points
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(c, chunk)| {
            let base = c * CHUNK;
            let mut runs: Vec<(u64, std::ops::Range<usize>)> = Vec::new();
            let mut open = false;
            for (i, p) in chunk.iter().enumerate() {
                if !finite(p) {
                    open = false;
                    continue;
                }
                let key = grid.key(p);
                if open
                    && let Some((k, r)) = runs.last_mut()
                    && *k == key
                {
                    r.end += 1;
                    continue;
                }
                runs.push((key, base + i..base + i + 1));
                open = true;
            }
            runs
        })
        .collect();
    let mut keyed: Vec<(u64, std::ops::Range<usize>)> = Vec::new();
    for r in chunk_runs {
        keyed.extend(r);
    }
    // (key, start) pairs are unique: the runs are disjoint.
    keyed.sort_unstable_by_key(|(k, r)| (*k, r.start));
    let mut voxel_starts = Vec::with_capacity(keyed.len() / 2 + 1);
    for (o, (k, _)) in keyed.iter().enumerate() {
        if o == 0 || keyed[o - 1].0 != *k {
            voxel_starts.push(o);
        }
    }
    voxel_starts.push(keyed.len());
    VoxelRuns {
        runs: keyed.into_iter().map(|(_, r)| r).collect(),
        voxel_starts,
    }
}

/// Voxels per parallel work item of the averaging passes (fixed: thread-count independent,
/// though each voxel's result does not depend on the split anyway).
const VOXEL_CHUNK: usize = 2048;

/// `f(voxel, its runs)` for every voxel, in voxel order, in parallel over fixed chunks.
fn per_voxel<T: Send + Default + Clone>(
    runs: &VoxelRuns,
    f: impl Fn(&[std::ops::Range<usize>]) -> T + Sync,
) -> Vec<T> {
    let voxels = runs.voxel_starts.len() - 1;
    let mut out = vec![T::default(); voxels];
    out.par_chunks_mut(VOXEL_CHUNK)
        .enumerate()
        .for_each(|(c, chunk)| {
            let first = c * VOXEL_CHUNK;
            for (j, slot) in chunk.iter_mut().enumerate() {
                let v = first + j;
                let own = &runs.runs[runs.voxel_starts[v]..runs.voxel_starts[v + 1]];
                *slot = f(own);
            }
        });
    out
}

/// The voxel means, attribute by attribute, with the arithmetic of
/// `voxel_downsample_reference` (sums in `f64` in ascending point order, divided by the
/// count; normals normalised, a zero mean staying zero; colours rounded half up).
fn voxel_means(cloud: &PointCloud, runs: &VoxelRuns) -> PointCloud {
    let count = |own: &[std::ops::Range<usize>]| -> usize { own.iter().map(|r| r.len()).sum() };
    let points = per_voxel(runs, |own| {
        let mut sp = Vector3::<f64>::zeros();
        let mut n = 0usize;
        for r in own {
            n += r.len();
            for p in &cloud.points[r.clone()] {
                sp += p.coords.cast::<f64>();
            }
        }
        Point3f::from((sp / n as f64).cast::<f32>())
    });
    let mut result = PointCloud::from_points(points);
    if let Some(ns) = cloud.normals.as_deref() {
        result.normals = Some(per_voxel(runs, |own| {
            let mut sn = Vector3::<f64>::zeros();
            for r in own {
                for nv in &ns[r.clone()] {
                    sn += nv.cast::<f64>();
                }
            }
            let mean_n = sn / count(own) as f64;
            let norm = mean_n.norm();
            if norm > 0.0 {
                (mean_n / norm).cast::<f32>()
            } else {
                Vector3f::zeros()
            }
        }));
    }
    if let Some(cs) = cloud.colors.as_deref() {
        result.colors = Some(per_voxel(runs, |own| {
            let mut sc = [0u64; 3];
            for r in own {
                for c in &cs[r.clone()] {
                    for k in 0..3 {
                        sc[k] += c[k] as u64;
                    }
                }
            }
            let n = count(own) as u64;
            sc.map(|s| ((s + n / 2) / n) as u8)
        }));
    }
    if let Some(is) = cloud.intensity.as_deref() {
        result.intensity = Some(per_voxel(runs, |own| {
            let mut si = 0.0f64;
            for r in own {
                for &x in &is[r.clone()] {
                    si += x as f64;
                }
            }
            (si / count(own) as f64) as f32
        }));
    }
    result
}

/// Min and max corners of the finite points, per fixed chunk in parallel. Min / max are
/// exact, so this equals [`PointCloud::bounds`] up to the sign of a zero, which neither the
/// grid origin `min - voxel / 2` nor the extent `max - origin` can tell apart.
fn finite_bounds(points: &[Point3f]) -> Option<(Point3f, Point3f)> {
    let parts: Vec<Option<([f32; 3], [f32; 3])>> =
        points.par_chunks(CHUNK).map(chunk_bounds).collect();
    let (lo, hi) = parts
        .into_iter()
        .flatten()
        .reduce(|(alo, ahi), (blo, bhi)| {
            (
                std::array::from_fn(|k| if blo[k] < alo[k] { blo[k] } else { alo[k] }),
                std::array::from_fn(|k| if bhi[k] > ahi[k] { bhi[k] } else { ahi[k] }),
            )
        })?;
    Some((Point3f::from(lo), Point3f::from(hi)))
}

/// Bounds of the finite points of one chunk: blocks of four all-finite points as twelve
/// lanes (lane `j` holds coordinate `j % 3`, which the compiler vectorises), the rest point
/// by point.
fn chunk_bounds(chunk: &[Point3f]) -> Option<([f32; 3], [f32; 3])> {
    let mut lo = [f32::INFINITY; 12];
    let mut hi = [f32::NEG_INFINITY; 12];
    let mut any = false;
    let add = |lo: &mut [f32; 12], hi: &mut [f32; 12], p: &Point3f| -> bool {
        if !finite(p) {
            return false;
        }
        for k in 0..3 {
            lo[k] = if p[k] < lo[k] { p[k] } else { lo[k] };
            hi[k] = if p[k] > hi[k] { p[k] } else { hi[k] };
        }
        true
    };
    let mut blocks = chunk.chunks_exact(4);
    for b in &mut blocks {
        let lanes = block_lanes(b);
        // Branch-free test of all twelve (an exponent of all ones is inf or NaN).
        let all_finite = lanes.iter().fold(true, |ok, v| {
            ok & (v.to_bits() & 0x7f80_0000 != 0x7f80_0000)
        });
        if all_finite {
            for j in 0..12 {
                lo[j] = if lanes[j] < lo[j] { lanes[j] } else { lo[j] };
                hi[j] = if lanes[j] > hi[j] { lanes[j] } else { hi[j] };
            }
            any = true;
        } else {
            for p in b {
                any |= add(&mut lo, &mut hi, p);
            }
        }
    }
    for p in blocks.remainder() {
        any |= add(&mut lo, &mut hi, p);
    }
    if !any {
        return None;
    }
    let fold = |v: &[f32; 12], pick: fn(f32, f32) -> f32| -> [f32; 3] {
        std::array::from_fn(|k| pick(pick(v[k], v[k + 3]), pick(v[k + 6], v[k + 9])))
    };
    Some((
        fold(&lo, |a, b| if b < a { b } else { a }),
        fold(&hi, |a, b| if b > a { b } else { a }),
    ))
}

/// The previous [`voxel_downsample`] (a sort of every point's (voxel, index) pair), kept
/// unchanged as the reference of the equality tests and the bench baseline; same output
/// bit for bit.
#[doc(hidden)]
pub fn voxel_downsample_reference(
    cloud: &PointCloud,
    voxel_size: f64,
) -> Result<PointCloud, CloudError> {
    if !(voxel_size.is_finite() && voxel_size > 0.0) {
        return Err(CloudError::InvalidParameter {
            name: "voxel_size",
            value: voxel_size.to_string(),
            reason: "must be positive and finite",
        });
    }
    cloud.validate().map_err(CloudError::InvalidCloud)?;
    let Some(bounds) = cloud.bounds() else {
        return Ok(PointCloud::from_points(Vec::new()));
    };
    let GridLayout {
        min_bound,
        bits: [bx, by, bz],
        ..
    } = GridLayout::new(&bounds.min, &bounds.max, voxel_size)?;
    let layout = KeyLayout {
        shift_x: by + bz,
        shift_y: bz,
    };
    let key_of = |p: &Point3f| -> u64 {
        // `voxel_size` divides as in Open3D: (p - min_bound) / voxel_size. The quotient is
        // >= 0.5 for finite points, so truncation is the floor.
        let r = (p.coords.cast::<f64>() - min_bound) / voxel_size;
        let ix = r.x as u64;
        let iy = r.y as u64;
        let iz = r.z as u64;
        (ix << layout.shift_x) | (iy << layout.shift_y) | iz
    };

    // (key, index) pairs, sorted by key then index: packed into one u64 and radix-sorted when
    // they fit (the common case), else a comparison sort. Either way the order is unique.
    let key_bits = bx + by + bz;
    let index_bits = crate::radix::bits_for(cloud.len() as u64);
    let keyed: Vec<(u64, u32)> = if key_bits + index_bits <= 64 {
        let mut packed: Vec<u64> = cloud
            .points
            .par_chunks(CHUNK)
            .enumerate()
            .flat_map_iter(|(c, chunk)| {
                let base = c * CHUNK;
                chunk
                    .iter()
                    .enumerate()
                    .filter(|(_, p)| finite(p))
                    .map(move |(i, p)| (key_of(p) << index_bits) | (base + i) as u64)
            })
            .collect();
        crate::radix::radix_sort_u64(&mut packed, key_bits + index_bits);
        let mask = (1u64 << index_bits) - 1;
        packed
            .iter()
            .map(|&k| (k >> index_bits, (k & mask) as u32))
            .collect()
    } else {
        let mut keyed: Vec<(u64, u32)> = cloud
            .points
            .par_chunks(CHUNK)
            .enumerate()
            .flat_map_iter(|(c, chunk)| {
                let base = c * CHUNK;
                chunk
                    .iter()
                    .enumerate()
                    .filter(|(_, p)| finite(p))
                    .map(move |(i, p)| (key_of(p), (base + i) as u32))
            })
            .collect();
        keyed.par_sort_unstable();
        keyed
    };

    // Run boundaries: start of each voxel's run in `keyed`.
    let mut starts: Vec<usize> = Vec::with_capacity(keyed.len() / 4 + 1);
    for i in 0..keyed.len() {
        if i == 0 || keyed[i].0 != keyed[i - 1].0 {
            starts.push(i);
        }
    }
    starts.push(keyed.len());
    let voxels = starts.len() - 1;

    let normals = cloud.normals.as_deref();
    let colors = cloud.colors.as_deref();
    let intensity = cloud.intensity.as_deref();

    struct Voxel {
        point: Point3f,
        normal: Vector3f,
        color: [u8; 3],
        intensity: f32,
    }
    let out: Vec<Voxel> = (0..voxels)
        .into_par_iter()
        .with_min_len(256)
        .map(|v| {
            let run = &keyed[starts[v]..starts[v + 1]];
            let n = run.len() as f64;
            let mut sp = Vector3::<f64>::zeros();
            let mut sn = Vector3::<f64>::zeros();
            let mut sc = [0u64; 3];
            let mut si = 0.0f64;
            for &(_, i) in run {
                let i = i as usize;
                sp += cloud.points[i].coords.cast::<f64>();
                if let Some(ns) = normals {
                    sn += ns[i].cast::<f64>();
                }
                if let Some(cs) = colors {
                    for k in 0..3 {
                        sc[k] += cs[i][k] as u64;
                    }
                }
                if let Some(is) = intensity {
                    si += is[i] as f64;
                }
            }
            let mean_n = sn / n;
            let norm = mean_n.norm();
            let count = run.len() as u64;
            Voxel {
                point: Point3f::from((sp / n).cast::<f32>()),
                normal: if norm > 0.0 {
                    (mean_n / norm).cast::<f32>()
                } else {
                    Vector3f::zeros()
                },
                color: sc.map(|s| ((s + count / 2) / count) as u8),
                intensity: (si / n) as f32,
            }
        })
        .collect();

    let points: Vec<Point3f> = out.iter().map(|v| v.point).collect();
    let mut result = PointCloud::from_points(points);
    if normals.is_some() {
        result.normals = Some(out.iter().map(|v| v.normal).collect());
    }
    if colors.is_some() {
        result.colors = Some(out.iter().map(|v| v.color).collect());
    }
    if intensity.is_some() {
        result.intensity = Some(out.iter().map(|v| v.intensity).collect());
    }
    Ok(result)
}

fn check_index(cloud: &PointCloud, index: &impl NearestNeighbors) -> Result<(), CloudError> {
    cloud.validate().map_err(CloudError::InvalidCloud)?;
    if index.len() != cloud.len() {
        return Err(CloudError::InvalidParameter {
            name: "index",
            value: format!("{} points", index.len()),
            reason: "must be built from the cloud's points",
        });
    }
    Ok(())
}

/// Statistical outlier removal with PCL `StatisticalOutlierRemoval` semantics.
///
/// For every finite point, `mean_d` is the mean Euclidean distance to its `k` nearest
/// neighbours *excluding itself* (PCL searches `k + 1` and skips the query; Open3D's
/// `remove_statistical_outlier` instead counts the point itself among its `nb_neighbors`, so
/// Open3D `nb_neighbors = k + 1` is the equivalent). With the mean `mu` and the sample standard
/// deviation `sigma` (divisor n - 1, as PCL and Open3D) of all `mean_d`, a point is kept when
/// `mean_d <= mu + std_ratio * sigma` (PCL; Open3D uses `<`). Points without any neighbour and
/// non-finite points are removed.
///
/// `index` must be built from `cloud.points`. Returns the filtered cloud and the kept indices
/// (ascending).
pub fn statistical_outlier_removal(
    cloud: &PointCloud,
    index: &impl BatchNeighbors,
    k: usize,
    std_ratio: f64,
) -> Result<(PointCloud, Vec<usize>), CloudError> {
    check_index(cloud, index)?;
    if k == 0 {
        return Err(CloudError::InvalidParameter {
            name: "k",
            value: "0".into(),
            reason: "need at least one neighbour",
        });
    }
    // Mean neighbour distance per point; NaN for points that cannot be judged. The k + 1
    // nearest (sorted) hold the point itself unless it has more than k exact duplicates.
    let lists = index.neighbor_lists(&cloud.points, Search::Knn(k + 1));
    let mean_d: Vec<f64> = (0..cloud.len())
        .into_par_iter()
        .with_min_len(1024)
        .map(|i| {
            if !finite(&cloud.points[i]) {
                return f64::NAN;
            }
            let (idx, d2) = lists.get(i);
            let mut sum = 0.0f64;
            let mut used = 0usize;
            let mut skipped_self = false;
            for (&j, &d) in idx.iter().zip(d2) {
                if !skipped_self && j as usize == i {
                    skipped_self = true;
                    continue;
                }
                if used == k {
                    break;
                }
                sum += (d as f64).sqrt();
                used += 1;
            }
            if used == 0 {
                f64::NAN
            } else {
                sum / used as f64
            }
        })
        .collect();
    let (mut s, mut s2, mut n) = (0.0f64, 0.0f64, 0usize);
    for &d in &mean_d {
        if d.is_finite() {
            s += d;
            s2 += d * d;
            n += 1;
        }
    }
    if n == 0 {
        return Ok((cloud.select(&[]), Vec::new()));
    }
    let mean = s / n as f64;
    let var = if n > 1 {
        ((s2 - s * s / n as f64) / (n as f64 - 1.0)).max(0.0)
    } else {
        0.0
    };
    let threshold = mean + std_ratio * var.sqrt();
    let kept: Vec<usize> = (0..mean_d.len())
        .filter(|&i| mean_d[i] <= threshold)
        .collect();
    Ok((cloud.select(&kept), kept))
}

/// Radius outlier removal: keeps the finite points that have at least `min_neighbors` other
/// points within `radius` (inclusive).
///
/// PCL `RadiusOutlierRemoval::setMinNeighborsInRadius(m)` counts neighbours excluding the
/// point itself, as here; Open3D `remove_radius_outlier(nb_points, radius)` counts the point
/// itself, so Open3D `nb_points = min_neighbors + 1` is the equivalent. `index` must be built
/// from `cloud.points`. Returns the filtered cloud and the kept indices (ascending).
pub fn radius_outlier_removal(
    cloud: &PointCloud,
    index: &impl BatchNeighbors,
    radius: f32,
    min_neighbors: usize,
) -> Result<(PointCloud, Vec<usize>), CloudError> {
    check_index(cloud, index)?;
    if !(radius.is_finite() && radius >= 0.0) {
        return Err(CloudError::InvalidParameter {
            name: "radius",
            value: radius.to_string(),
            reason: "must be non-negative and finite",
        });
    }
    // A hybrid search stops counting once enough neighbours are found; batched.
    let lists = index.neighbor_sets(
        &cloud.points,
        Search::Hybrid {
            radius,
            max_nn: min_neighbors + 1,
        },
    );
    let keep: Vec<bool> = (0..cloud.len())
        .into_par_iter()
        .with_min_len(1024)
        .map(|i| {
            finite(&cloud.points[i])
                && lists.get(i).0.iter().filter(|&&n| n as usize != i).count() >= min_neighbors
        })
        .collect();
    let kept: Vec<usize> = (0..keep.len()).filter(|&i| keep[i]).collect();
    Ok((cloud.select(&kept), kept))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::KdTree;

    fn grid_cloud() -> PointCloud {
        let mut pts = vec![];
        for x in 0..10 {
            for y in 0..10 {
                pts.push(Point3f::new(x as f32 * 0.01, y as f32 * 0.01, 0.0));
            }
        }
        PointCloud::from_points(pts)
    }

    #[test]
    fn crop_is_inclusive_and_drops_nan() {
        let mut c = grid_cloud();
        c.points.push(Point3f::new(f32::NAN, 0.02, 0.0));
        c.points.push(Point3f::new(f32::INFINITY, 0.02, 0.0));
        c.width = c.points.len();
        c.colors = Some((0..c.len()).map(|i| [i as u8, 0, 0]).collect());
        let lo = Point3f::new(0.02, 0.02, 0.0);
        let hi = Point3f::new(0.04, 0.05, 0.0);
        let idx = crop_box_indices(&c, lo, hi);
        // x in {0.02, 0.03, 0.04} (f32 products equal the f32 literals), y in {0.02..0.05}.
        assert_eq!(idx.len(), 3 * 4);
        let out = crop_box(&c, lo, hi);
        assert_eq!(out.len(), 12);
        assert_eq!(out.colors.as_ref().unwrap()[0][0] as usize, idx[0]);
        assert!(out.validate().is_ok());
        let all = crop_box(
            &c,
            Point3f::new(f32::NEG_INFINITY, f32::NEG_INFINITY, f32::NEG_INFINITY),
            Point3f::new(f32::INFINITY, f32::INFINITY, f32::INFINITY),
        );
        assert_eq!(all.len(), 100);
    }

    #[test]
    fn invalid_attributes_never_panic() {
        let mut c = grid_cloud();
        c.normals = Some(vec![Vector3f::z(); 3]); // wrong length
        let out = crop_box(&c, Point3f::new(0.0, 0.0, 0.0), Point3f::new(1.0, 1.0, 1.0));
        assert_eq!(out.len(), 100);
        assert!(out.normals.is_none());
        let tree = KdTree::new(&c.points).unwrap();
        assert!(statistical_outlier_removal(&c, &tree, 4, 1.0).is_err());
        assert!(voxel_downsample(&c, 0.01).is_err());
    }

    #[test]
    fn remove_points_at_drops_sentinel() {
        let origin = Point3f::new(0.9637014, 0.02123857, 0.33466165);
        let mut c = grid_cloud();
        for _ in 0..5 {
            c.points.push(origin);
        }
        c.width = c.points.len();
        let out = remove_points_at(&c, origin, 0.0);
        assert_eq!(out.len(), 100);
        let out = remove_points_at(&c, Point3f::new(0.0, 0.0, 0.0), 0.0101);
        assert_eq!(out.len(), 105 - 3);
    }

    #[test]
    fn voxel_centroids_and_order() {
        // Two points per voxel of 0.1: centroid in the middle.
        let pts = vec![
            Point3f::new(0.31, 0.0, 0.0),
            Point3f::new(0.0, 0.0, 0.0),
            Point3f::new(0.02, 0.0, 0.0),
            Point3f::new(0.33, 0.0, 0.0),
            Point3f::new(f32::NAN, 0.0, 0.0),
        ];
        let mut c = PointCloud::from_points(pts);
        c.normals = Some(vec![
            Vector3f::new(0.0, 0.0, 1.0),
            Vector3f::new(1.0, 0.0, 0.0),
            Vector3f::new(0.0, 1.0, 0.0),
            Vector3f::new(0.0, 0.0, 1.0),
            Vector3f::new(0.0, 0.0, 1.0),
        ]);
        c.colors = Some(vec![
            [10, 0, 0],
            [0, 0, 0],
            [3, 0, 0],
            [20, 0, 0],
            [0, 0, 0],
        ]);
        let v = voxel_downsample(&c, 0.1).unwrap();
        assert_eq!(v.len(), 2);
        // min_bound = -0.05: voxel 0 holds x in [-0.05, 0.05), voxel 3 holds [0.25, 0.35).
        assert!((v.points[0].x - 0.01).abs() < 1e-7);
        assert!((v.points[1].x - 0.32).abs() < 1e-6);
        let n0 = v.normals.as_ref().unwrap()[0];
        assert!((n0 - Vector3f::new(1.0, 1.0, 0.0).normalize()).norm() < 1e-6);
        assert_eq!(v.colors.as_ref().unwrap()[0], [2, 0, 0]); // (0 + 3) / 2 = 1.5 -> 2
        assert_eq!(v.colors.as_ref().unwrap()[1], [15, 0, 0]);
        assert!(voxel_downsample(&c, 0.0).is_err());
        assert!(voxel_downsample(&c, f64::NAN).is_err());
    }

    #[test]
    fn voxel_output_sorted_by_key_and_deterministic() {
        let mut pts = vec![];
        let mut s = 12345u64;
        for _ in 0..20000 {
            let mut r = || {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((s >> 40) as f32) / (1u64 << 24) as f32
            };
            pts.push(Point3f::new(r(), r() * 0.5, r() * 0.2));
        }
        let c = PointCloud::from_points(pts);
        let a = voxel_downsample(&c, 0.05).unwrap();
        let b = voxel_downsample(&c, 0.05).unwrap();
        assert_eq!(a, b);
        // Sorted by voxel index (x major).
        let min = c.bounds().unwrap().min.coords.cast::<f64>() - Vector3::repeat(0.025);
        let keys: Vec<(i64, i64, i64)> = a
            .points
            .iter()
            .map(|p| {
                let r = (p.coords.cast::<f64>() - min) / 0.05;
                (r.x.floor() as i64, r.y.floor() as i64, r.z.floor() as i64)
            })
            .collect();
        assert!(keys.windows(2).all(|w| w[0] < w[1]));
        // 20 x 10 x 4 voxels (plus the half-voxel border row) are all occupied at this density.
        assert!(a.len() >= 20 * 10 * 4);
    }

    /// Bit-for-bit equality of two voxel results (or the same error).
    fn same_bits(
        a: &Result<PointCloud, CloudError>,
        b: &Result<PointCloud, CloudError>,
    ) -> Result<(), String> {
        fn bits3(v: impl Iterator<Item = [f32; 3]>) -> Vec<[u32; 3]> {
            v.map(|c| c.map(f32::to_bits)).collect()
        }
        match (a, b) {
            (Ok(a), Ok(b)) => {
                let pa = bits3(a.points.iter().map(|p| [p.x, p.y, p.z]));
                let pb = bits3(b.points.iter().map(|p| [p.x, p.y, p.z]));
                let na = a
                    .normals
                    .as_ref()
                    .map(|v| bits3(v.iter().map(|n| [n.x, n.y, n.z])));
                let nb = b
                    .normals
                    .as_ref()
                    .map(|v| bits3(v.iter().map(|n| [n.x, n.y, n.z])));
                let ia = a
                    .intensity
                    .as_ref()
                    .map(|v| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>());
                let ib = b
                    .intensity
                    .as_ref()
                    .map(|v| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>());
                if pa != pb {
                    return Err(format!("points differ ({} vs {})", pa.len(), pb.len()));
                }
                if na != nb {
                    return Err("normals differ".into());
                }
                if a.colors != b.colors {
                    return Err("colours differ".into());
                }
                if ia != ib {
                    return Err("intensities differ".into());
                }
                if (a.width, a.height) != (b.width, b.height) {
                    return Err("shape differs".into());
                }
                Ok(())
            }
            (Err(a), Err(b)) if a.to_string() == b.to_string() => Ok(()),
            (a, b) => Err(format!(
                "{:?} vs {:?}",
                a.as_ref().map(PointCloud::len),
                b.as_ref().map(PointCloud::len)
            )),
        }
    }

    /// A random cloud: uniform points in a cube of half-side `scale` around `offset`, with
    /// runs of small steps (as a scanned cloud is stored), exact duplicates, signed zeros and
    /// non-finite coordinates; attributes by the bits of `attrs` (1 normals, 2 colours, 4
    /// intensity).
    fn random_cloud(
        seed: u64,
        n: usize,
        scale: f32,
        offset: f32,
        bad: u32,
        attrs: u8,
    ) -> PointCloud {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let mut points: Vec<Point3f> = Vec::with_capacity(n);
        for i in 0..n {
            let r = rng.random_range(0..1000u32);
            let p = if r < bad {
                let mut p = Point3f::new(offset, offset, offset);
                p[rng.random_range(0..3usize)] =
                    [f32::NAN, f32::INFINITY, f32::NEG_INFINITY][rng.random_range(0..3usize)];
                p
            } else if r < 150 && i > 0 {
                points[rng.random_range(0..i)] // an exact duplicate
            } else if r < 600 && i > 0 {
                let step = scale * 1e-3;
                points[i - 1]
                    + Vector3f::new(rng.random::<f32>() * step, 0.0, rng.random::<f32>() * step)
            } else if r < 620 {
                Point3f::new(
                    if rng.random::<bool>() { 0.0 } else { -0.0 },
                    if rng.random::<bool>() { 0.0 } else { -0.0 },
                    offset,
                )
            } else {
                Point3f::new(
                    offset + scale * (2.0 * rng.random::<f32>() - 1.0),
                    offset + scale * (2.0 * rng.random::<f32>() - 1.0),
                    offset + scale * (2.0 * rng.random::<f32>() - 1.0),
                )
            };
            points.push(p);
        }
        let mut c = PointCloud::from_points(points);
        if attrs & 1 != 0 {
            c.normals = Some(
                (0..n)
                    .map(|_| match rng.random_range(0..3u32) {
                        // Opposite unit normals: a voxel can average to zero.
                        0 => Vector3f::z(),
                        1 => -Vector3f::z(),
                        _ => Vector3f::new(rng.random(), rng.random(), rng.random()),
                    })
                    .collect(),
            );
        }
        if attrs & 2 != 0 {
            c.colors = Some(
                (0..n)
                    .map(|_| [rng.random(), rng.random(), rng.random()])
                    .collect(),
            );
        }
        if attrs & 4 != 0 {
            c.intensity = Some((0..n).map(|_| rng.random::<f32>() * 1000.0).collect());
        }
        c
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(300))]
        /// The run-sorting implementation equals the point-sorting reference bit for bit:
        /// random clouds with duplicates, runs, signed zeros and non-finite points, huge and
        /// tiny coordinates and voxels (packed radix path, 64-bit pair path and the errors),
        /// with and without attributes.
        #[test]
        fn voxel_downsample_equals_reference(
            seed in 0u64..u64::MAX,
            n in 0usize..3000,
            log_scale in -6.0f32..6.0,
            offset_kind in 0u8..4,
            log_voxel in -7.5f64..0.7,
            bad in 0u32..60,
            attrs in 0u8..8,
        ) {
            let scale = 10f32.powf(log_scale);
            let offset = [0.0, scale * 3.0, -1e4, 1e6][offset_kind as usize];
            let c = random_cloud(seed, n, scale, offset, bad, attrs);
            let voxel = scale as f64 * 10f64.powf(log_voxel);
            let r = same_bits(&voxel_downsample(&c, voxel), &voxel_downsample_reference(&c, voxel));
            proptest::prop_assert!(r.is_ok(), "{}", r.err().unwrap_or_default());
        }
    }

    #[test]
    fn voxel_downsample_equals_reference_across_chunks_and_threads() {
        // Several chunks of CHUNK points, runs crossing their borders, all attributes.
        let c = random_cloud(3, 5 * CHUNK + 17, 0.3, 0.5, 5, 7);
        let reference = voxel_downsample_reference(&c, 0.004);
        assert!(reference.as_ref().unwrap().len() > 1000);
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let out = pool.install(|| voxel_downsample(&c, 0.004));
            same_bits(&out, &reference).unwrap();
        }
        // Keys wider than 64 - index bits: the comparison-sort path.
        let wide = voxel_downsample(&c, 1e-6);
        same_bits(&wide, &voxel_downsample_reference(&c, 1e-6)).unwrap();
        assert!(wide.unwrap().len() > c.len() / 2);
    }

    #[test]
    fn voxel_keys_exact_next_to_voxel_boundaries() {
        // Coordinates within a few f32 ulp of the voxel boundaries, where the f32 estimate
        // of `Approx32` must give way to the f64 division.
        for (origin, voxel) in [
            (0.0f32, 0.0042f64),
            (0.3, 0.0042),
            (-1.7, 0.01),
            (5.0, 0.001),
        ] {
            let min_bound = origin as f64 - voxel / 2.0;
            let mut pts = vec![Point3f::new(origin, origin, origin)];
            for k in 1..300u32 {
                let edge = (min_bound + k as f64 * voxel) as f32;
                let mut x = edge;
                for _ in 0..4 {
                    x = x.next_down();
                }
                for _ in 0..9 {
                    pts.push(Point3f::new(x, edge, edge.next_down()));
                    x = x.next_up();
                }
            }
            let c = PointCloud::from_points(pts);
            assert!(
                Approx32::new(
                    Vector3::repeat(min_bound),
                    Vector3::repeat(310.0 * voxel),
                    Vector3::repeat(310.0),
                    voxel
                )
                .is_some()
            );
            let out = voxel_downsample(&c, voxel);
            same_bits(&out, &voxel_downsample_reference(&c, voxel)).unwrap();
            let n = out.unwrap().len();
            assert!(n >= 2 * 299, "{n} voxels: not both sides of the boundaries");
        }
    }

    #[test]
    fn axis_index_matches_division_at_voxel_boundaries() {
        // Quotients next to integers take the dividing path; all agree with the division.
        for voxel in [0.0042, 0.1, 1e-5, 3.0, 0.3] {
            let a = AxisIndex::new(voxel);
            for k in [0u64, 1, 2, 7, 1000, 123_456, 1 << 40] {
                let mut d = k as f64 * voxel;
                for _ in 0..4 {
                    d = f64::from_bits(d.to_bits().saturating_sub(1));
                }
                for _ in 0..8 {
                    assert_eq!(a.of(d), (d / voxel) as u64, "voxel {voxel} d {d}");
                    d = f64::from_bits(d.to_bits() + 1);
                }
            }
        }
    }

    #[test]
    fn statistical_removes_far_point() {
        let mut c = grid_cloud();
        c.points.push(Point3f::new(0.5, 0.5, 0.5));
        c.width = c.points.len();
        let tree = KdTree::new(&c.points).unwrap();
        let (out, kept) = statistical_outlier_removal(&c, &tree, 8, 1.0).unwrap();
        assert_eq!(kept.len(), 100);
        assert_eq!(out.len(), 100);
        assert!(!kept.contains(&100));
    }

    #[test]
    fn radius_removes_isolated_point() {
        let mut c = grid_cloud();
        c.points.push(Point3f::new(0.5, 0.5, 0.5));
        c.width = c.points.len();
        let tree = KdTree::new(&c.points).unwrap();
        // Corner grid points have 3 neighbours within 0.0142 (2 edge + 1 diagonal).
        let (_, kept) = radius_outlier_removal(&c, &tree, 0.0142, 3).unwrap();
        assert_eq!(kept.len(), 100);
        let (_, kept) = radius_outlier_removal(&c, &tree, 0.0142, 4).unwrap();
        assert_eq!(kept.len(), 100 - 4);
        assert!(radius_outlier_removal(&c, &tree, f32::NAN, 3).is_err());
    }
}
