//! Batched neighbour search: the neighbourhoods of many query points at once.
//!
//! Normals and FPFH query every point of a cloud with one fixed radius. For that, a cell list
//! (uniform grid with cells no smaller than the radius, the classic molecular-dynamics
//! structure) beats per-query tree descents several times over: queries are grouped by cell, the
//! candidates of the 27 surrounding cells are gathered once per group into a contiguous buffer,
//! and each query scans that buffer. The result is *identical* to the per-query searches of
//! [`NearestNeighbors`] (exact `f32` distances computed with the same expression as
//! `BruteForce`, sorted by (distance, index)), so callers can switch freely.

use partloc_core::Point3f;
use partloc_core::knn::{BruteForce, NearestNeighbors, Neighbor};
use rayon::prelude::*;

use crate::KdTree;

/// Which neighbours a batched query returns (the point itself included when it is indexed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Search {
    /// The `k` nearest points (Open3D `KDTreeSearchParamKNN`, PCL `setKSearch`).
    Knn(usize),
    /// All points within the radius, metres, inclusive (Open3D `KDTreeSearchParamRadius`, PCL
    /// `setRadiusSearch`).
    Radius(f32),
    /// At most `max_nn` nearest points within `radius` (Open3D `KDTreeSearchParamHybrid`).
    Hybrid {
        /// Search radius, metres.
        radius: f32,
        /// Neighbour cap.
        max_nn: usize,
    },
}

impl Search {
    /// Runs this search for one query.
    pub fn run(&self, index: &impl NearestNeighbors, query: &Point3f, out: &mut Vec<Neighbor>) {
        match *self {
            Search::Knn(k) => index.knn(query, k, out),
            Search::Radius(r) => index.within_radius(query, r, out),
            Search::Hybrid { radius, max_nn } => index.hybrid(query, radius, max_nn, out),
        }
    }
}

/// Neighbour lists of a batch of queries, stored flat (sorted by distance, then index).
#[derive(Debug, Clone, Default)]
pub struct NeighborLists {
    /// List position of each query when the lists are stored in another order.
    slot: Option<Vec<u32>>,
    offsets: Vec<usize>,
    index: Vec<u32>,
    dist2: Vec<f32>,
}

impl PartialEq for NeighborLists {
    fn eq(&self, other: &Self) -> bool {
        self.len() == other.len() && (0..self.len()).all(|q| self.get(q) == other.get(q))
    }
}

impl NeighborLists {
    /// Number of queries.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// True without queries.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Indices and squared distances of query `q`'s neighbours.
    pub fn get(&self, q: usize) -> (&[u32], &[f32]) {
        let s = match &self.slot {
            Some(slot) => slot[q] as usize,
            None => q,
        };
        let r = self.offsets[s]..self.offsets[s + 1];
        (&self.index[r.clone()], &self.dist2[r])
    }

    /// Total number of neighbours over all queries.
    pub fn total(&self) -> usize {
        self.index.len()
    }

    fn from_parts(parts: Vec<(Vec<u32>, Vec<f32>, Vec<u32>)>, slot: Option<Vec<u32>>) -> Self {
        let total: usize = parts.iter().map(|p| p.0.len()).sum();
        let lists_n: usize = parts.iter().map(|p| p.2.len()).sum();
        let mut lists = NeighborLists {
            slot,
            offsets: Vec::with_capacity(lists_n + 1),
            index: Vec::with_capacity(total),
            dist2: Vec::with_capacity(total),
        };
        lists.offsets.push(0);
        let mut end = 0usize;
        for (idx, d2, counts) in parts {
            lists.index.extend_from_slice(&idx);
            lists.dist2.extend_from_slice(&d2);
            for c in counts {
                end += c as usize;
                lists.offsets.push(end);
            }
        }
        lists
    }
}

/// Queries per parallel work item of the generic path.
const QUERY_CHUNK: usize = 256;

/// Neighbour lists by one [`NearestNeighbors`] query per point (parallel, in fixed chunks).
pub fn lists_per_query(
    index: &impl NearestNeighbors,
    queries: &[Point3f],
    search: Search,
) -> NeighborLists {
    let parts: Vec<(Vec<u32>, Vec<f32>, Vec<u32>)> = queries
        .par_chunks(QUERY_CHUNK)
        .map(|chunk| {
            let mut buf = Vec::new();
            let (mut idx, mut d2, mut counts) = (Vec::new(), Vec::new(), Vec::new());
            for q in chunk {
                search.run(index, q, &mut buf);
                for n in &buf {
                    idx.push(n.index as u32);
                    d2.push(n.dist2);
                }
                counts.push(buf.len() as u32);
            }
            (idx, d2, counts)
        })
        .collect();
    NeighborLists::from_parts(parts, None)
}

/// Neighbour searches for many queries at once.
///
/// The provided method loops over [`NearestNeighbors`] queries; [`KdTree`] overrides it with a
/// cell list for radius and hybrid searches. Both give identical lists.
pub trait BatchNeighbors: NearestNeighbors + Sized {
    /// The neighbour lists of `queries`, in query order.
    fn neighbor_lists(&self, queries: &[Point3f], search: Search) -> NeighborLists {
        lists_per_query(self, queries, search)
    }

    /// The same neighbour *sets* as [`neighbor_lists`](Self::neighbor_lists), each in an
    /// unspecified but deterministic order (a function of the index and the query point
    /// only). Cheaper where the consumer sums over neighbours and needs no order (normals,
    /// FPFH).
    fn neighbor_sets(&self, queries: &[Point3f], search: Search) -> NeighborLists {
        self.neighbor_lists(queries, search)
    }
}

impl BatchNeighbors for BruteForce {}

impl KdTree {
    fn batch(&self, queries: &[Point3f], search: Search, sorted: bool) -> NeighborLists {
        let (radius, mode) = match search {
            Search::Radius(r) => (
                r,
                GridMode::Within {
                    radius: r,
                    max_nn: usize::MAX,
                },
            ),
            Search::Hybrid { radius, max_nn } => (radius, GridMode::Within { radius, max_nn }),
            Search::Knn(k) => match self.knn_cover_radius(k) {
                Some(r) => (r, GridMode::Knn { k, covered2: r * r }),
                None => return lists_per_query(self, queries, search),
            },
        };
        match CellGrid::new(self.finite_points(), radius) {
            Some(grid) => grid.lists(self, queries, mode, sorted),
            None => lists_per_query(self, queries, search),
        }
    }

    /// A radius that holds the `k` nearest neighbours of most points: 1.25 x the 90th
    /// percentile of the k-th neighbour distance over up to 256 evenly spaced points. `None`
    /// when a grid would not help (k = 0, k >= the point count, or a zero radius).
    fn knn_cover_radius(&self, k: usize) -> Option<f32> {
        let pts = self.finite_points();
        if k == 0 || k >= pts.len() {
            return None;
        }
        let samples = pts.len().min(256);
        let mut buf = Vec::new();
        let mut d: Vec<f32> = (0..samples)
            .map(|s| {
                self.knn(&pts[s * pts.len() / samples], k, &mut buf);
                buf.last().map_or(0.0, |n| n.dist2.sqrt())
            })
            .collect();
        d.sort_unstable_by(f32::total_cmp);
        let r = d[(samples * 9 / 10).min(samples - 1)] * 1.25;
        (r.is_finite() && r > 0.0).then_some(r)
    }
}

/// What a cell-list batch computes.
#[derive(Debug, Clone, Copy)]
enum GridMode {
    /// At most `max_nn` nearest within `radius` (`usize::MAX`: all).
    Within { radius: f32, max_nn: usize },
    /// The `k` nearest; exact from the grid when the k-th lies within `sqrt(covered2)` (the
    /// radius the cells were built for), else from the tree.
    Knn { k: usize, covered2: f32 },
}

/// A cell list over a [`KdTree`]'s points, built once for a maximum radius and reused for many
/// batches (e.g. the correspondences of every ICP iteration). Answers exactly what the tree's
/// per-query `within_radius` / `hybrid` / `nearest`-within-radius would.
pub struct RadiusGrid<'a> {
    tree: &'a KdTree,
    grid: Option<CellGrid>,
    max_radius: f32,
}

impl std::fmt::Debug for RadiusGrid<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RadiusGrid")
            .field("max_radius", &self.max_radius)
            .field("cells", &self.grid.as_ref().map_or(0, |g| g.keys.len()))
            .finish()
    }
}

impl KdTree {
    /// A reusable cell list for radius queries up to `max_radius` (metres). Build cost is about
    /// one sort of the points; unusable radii (not positive and finite, or tiny against the
    /// extent) make every query fall back to the tree.
    pub fn radius_grid(&self, max_radius: f32) -> RadiusGrid<'_> {
        RadiusGrid {
            tree: self,
            grid: CellGrid::new(self.finite_points(), max_radius),
            max_radius,
        }
    }
}

impl RadiusGrid<'_> {
    /// Hybrid search (at most `max_nn` nearest within `radius`, sorted) for every query;
    /// `radius > max_radius` falls back to per-query tree searches.
    pub fn neighbor_lists(&self, queries: &[Point3f], radius: f32, max_nn: usize) -> NeighborLists {
        match &self.grid {
            Some(g) if radius <= self.max_radius => g.lists(
                self.tree,
                queries,
                GridMode::Within { radius, max_nn },
                true,
            ),
            _ => lists_per_query(self.tree, queries, Search::Hybrid { radius, max_nn }),
        }
    }

    /// The nearest point within `radius` (inclusive) of each query, `None` where there is none
    /// (ties to the smaller index, like `BruteForce`).
    pub fn nearest_within(&self, queries: &[Point3f], radius: f32) -> Vec<Option<Neighbor>> {
        let lists = self.neighbor_lists(queries, radius, 1);
        (0..queries.len())
            .map(|q| {
                let (i, d) = lists.get(q);
                i.first().map(|&index| Neighbor {
                    index: index as usize,
                    dist2: d[0],
                })
            })
            .collect()
    }
}

impl BatchNeighbors for KdTree {
    fn neighbor_lists(&self, queries: &[Point3f], search: Search) -> NeighborLists {
        self.batch(queries, search, true)
    }

    fn neighbor_sets(&self, queries: &[Point3f], search: Search) -> NeighborLists {
        self.batch(queries, search, false)
    }
}

/// Sorts (key, index) pairs by key then index; keys are at most `max_key`. Packs both into one
/// `u64` for a radix sort when they fit, else sorts the pairs (the result is the same).
fn sort_pairs(pairs: &mut [(u64, u32)], max_key: u64) {
    let index_bits = crate::radix::bits_for(pairs.len() as u64);
    let key_bits = crate::radix::bits_for(max_key);
    if key_bits + index_bits <= 64 {
        let mut packed: Vec<u64> = pairs
            .iter()
            .map(|&(k, i)| (k << index_bits) | i as u64)
            .collect();
        crate::radix::radix_sort_u64(&mut packed, key_bits + index_bits);
        let mask = (1u64 << index_bits) - 1;
        for (dst, &k) in pairs.iter_mut().zip(&packed) {
            *dst = (k >> index_bits, (k & mask) as u32);
        }
    } else {
        pairs.par_sort_unstable();
    }
}

/// Points bucketed into cubic cells of edge >= the search radius.
struct CellGrid {
    /// Cell edge (slightly above the radius).
    cell: f64,
    /// Corner of cell (0, 0, 0).
    origin: [f64; 3],
    /// Cells per axis.
    dims: [i64; 3],
    /// Occupied cell keys, ascending, and the start of each cell's run in `points`.
    keys: Vec<u64>,
    starts: Vec<u32>,
    /// Start of every cell's run by key (all cells, occupied or not) when the grid is small
    /// against the point count: O(1) lookups instead of binary searches.
    dense: Option<Vec<u32>>,
    /// Points sorted by cell (then by index), with their compact tree indices.
    points: Vec<Point3f>,
    compact: Vec<u32>,
}

impl CellGrid {
    /// `None` when a grid is unsuitable (no points, radius not positive and finite, or so small
    /// against the extent that cell keys would not fit in 63 bits).
    fn new(points: &[Point3f], radius: f32) -> Option<CellGrid> {
        if points.is_empty() || !(radius.is_finite() && radius > 0.0) {
            return None;
        }
        // Margin: a neighbour within `radius` must lie in an adjacent cell despite rounding.
        let cell = radius as f64 * (1.0 + 1e-6) + 1e-12;
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in points {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k] as f64);
                hi[k] = hi[k].max(p[k] as f64);
            }
        }
        let mut dims = [0i64; 3];
        let mut cells = 1.0f64;
        for k in 0..3 {
            let d = ((hi[k] - lo[k]) / cell).floor() + 1.0;
            cells *= d;
            dims[k] = d as i64;
        }
        if cells.is_nan() || cells >= (1u64 << 62) as f64 {
            return None;
        }
        let key = |c: [i64; 3]| -> u64 { ((c[0] * dims[1] + c[1]) * dims[2] + c[2]) as u64 };
        let coord = |p: &Point3f| -> [i64; 3] {
            let mut c = [0i64; 3];
            for k in 0..3 {
                c[k] = (((p[k] as f64 - lo[k]) / cell).floor() as i64).clamp(0, dims[k] - 1);
            }
            c
        };
        let mut keyed: Vec<(u64, u32)> = points
            .par_iter()
            .enumerate()
            .with_min_len(4096)
            .map(|(i, p)| (key(coord(p)), i as u32))
            .collect();
        sort_pairs(&mut keyed, cells as u64);
        let mut keys = Vec::new();
        let mut starts = Vec::new();
        for (i, &(k, _)) in keyed.iter().enumerate() {
            if keys.last() != Some(&k) {
                keys.push(k);
                starts.push(i as u32);
            }
        }
        starts.push(keyed.len() as u32);
        let dense = (cells <= (4 * points.len() + 65_536) as f64).then(|| {
            let total = cells as usize;
            let mut dense = vec![0u32; total + 1];
            // dense[k] = number of points in cells < k.
            let mut next = 0usize;
            for (c, &k) in keys.iter().enumerate() {
                for slot in &mut dense[next..=k as usize] {
                    *slot = starts[c];
                }
                next = k as usize + 1;
            }
            for slot in &mut dense[next..] {
                *slot = keyed.len() as u32;
            }
            dense
        });
        Some(CellGrid {
            cell,
            origin: lo,
            dims,
            keys,
            starts,
            dense,
            points: keyed.iter().map(|&(_, i)| points[i as usize]).collect(),
            compact: keyed.iter().map(|&(_, i)| i).collect(),
        })
    }

    /// Cell coordinates of an arbitrary (finite) point; may lie outside the grid.
    fn coord(&self, p: &Point3f) -> [i64; 3] {
        let mut c = [0i64; 3];
        for k in 0..3 {
            let f = ((p[k] as f64 - self.origin[k]) / self.cell).floor();
            // Far outside: any coordinate beyond the grid +-2 behaves the same.
            c[k] = f.clamp(-2.0, (self.dims[k] + 1) as f64) as i64;
        }
        c
    }

    fn cell_range(&self, c: [i64; 3]) -> Option<std::ops::Range<usize>> {
        for k in 0..3 {
            if c[k] < 0 || c[k] >= self.dims[k] {
                return None;
            }
        }
        let key = ((c[0] * self.dims[1] + c[1]) * self.dims[2] + c[2]) as u64;
        if let Some(d) = &self.dense {
            let r = d[key as usize] as usize..d[key as usize + 1] as usize;
            return (!r.is_empty()).then_some(r);
        }
        let i = self.keys.binary_search(&key).ok()?;
        Some(self.starts[i] as usize..self.starts[i + 1] as usize)
    }

    fn lists(
        &self,
        tree: &KdTree,
        queries: &[Point3f],
        mode: GridMode,
        sorted: bool,
    ) -> NeighborLists {
        let (radius, max_nn) = match mode {
            GridMode::Within { radius, max_nn } => (radius, max_nn),
            GridMode::Knn { k, .. } => (f32::INFINITY, k),
        };
        let r2 = radius * radius;
        // Queries grouped by cell; non-finite queries have no neighbours (own group).
        // Query cells are clamped to [-2, dims + 1] per axis; shifted by 2 they pack into a
        // key like the points' cells. Non-finite queries get the key past the end.
        let qd = [self.dims[0] + 4, self.dims[1] + 4, self.dims[2] + 4];
        let invalid = (qd[0] * qd[1] * qd[2]) as u64;
        let mut keyed: Vec<(u64, u32)> = queries
            .par_iter()
            .enumerate()
            .with_min_len(4096)
            .map(|(i, q)| {
                let k = if q.x.is_finite() && q.y.is_finite() && q.z.is_finite() {
                    let c = self.coord(q);
                    (((c[0] + 2) * qd[1] + c[1] + 2) * qd[2] + c[2] + 2) as u64
                } else {
                    invalid
                };
                (k, i as u32)
            })
            .collect();
        sort_pairs(&mut keyed, invalid);
        let decode = |k: u64| -> [i64; 3] {
            if k == invalid {
                return [i64::MIN; 3];
            }
            let k = k as i64;
            [
                k / (qd[1] * qd[2]) - 2,
                (k / qd[2]) % qd[1] - 2,
                k % qd[2] - 2,
            ]
        };
        let order: Vec<([i64; 3], u32)> = keyed.iter().map(|&(k, i)| (decode(k), i)).collect();
        // Group boundaries.
        let mut groups: Vec<usize> = Vec::new();
        for i in 0..order.len() {
            if i == 0 || order[i].0 != order[i - 1].0 {
                groups.push(i);
            }
        }
        groups.push(order.len());
        let n_groups = groups.len() - 1;
        // A hybrid search whose candidates vastly outnumber max_nn is cheaper on the tree.
        let candidate_limit = max_nn.saturating_mul(8).saturating_add(256);
        const GROUP_CHUNK: usize = 16;

        // Per chunk of groups, in group order: flat neighbour indices, distances and counts.
        let parts: Vec<(Vec<u32>, Vec<f32>, Vec<u32>)> = (0..n_groups.div_ceil(GROUP_CHUNK))
            .into_par_iter()
            .map(|chunk| {
                let g_end = ((chunk + 1) * GROUP_CHUNK).min(n_groups);
                // Reserve once (growth would copy the lists repeatedly).
                let n_queries = groups[g_end] - groups[chunk * GROUP_CHUNK];
                let expect = n_queries * max_nn.min(48);
                let mut idx: Vec<u32> = Vec::with_capacity(expect);
                let mut d2s: Vec<f32> = Vec::with_capacity(expect);
                let mut counts: Vec<u32> = Vec::with_capacity(n_queries);
                let mut cand: Vec<Point3f> = Vec::new();
                let mut cand_idx: Vec<u32> = Vec::new();
                let mut keys: Vec<u64> = Vec::new();
                let mut buf: Vec<Neighbor> = Vec::new();
                for g in chunk * GROUP_CHUNK..g_end {
                    let members = &order[groups[g]..groups[g + 1]];
                    let c = members[0].0;
                    if c[0] == i64::MIN {
                        counts.extend(members.iter().map(|_| 0u32));
                        continue;
                    }
                    cand.clear();
                    cand_idx.clear();
                    for dx in -1..=1 {
                        for dy in -1..=1 {
                            for dz in -1..=1 {
                                if let Some(r) = self.cell_range([c[0] + dx, c[1] + dy, c[2] + dz])
                                {
                                    cand.extend_from_slice(&self.points[r.clone()]);
                                    cand_idx.extend(
                                        self.compact[r].iter().map(|&i| tree.original_index(i)),
                                    );
                                }
                            }
                        }
                    }
                    let use_tree = match mode {
                        GridMode::Within { .. } => {
                            max_nn != usize::MAX && cand.len() > candidate_limit
                        }
                        GridMode::Knn { k, .. } => cand.len() < k || cand.len() > candidate_limit,
                    };
                    for &(_, qi) in members {
                        let q = &queries[qi as usize];
                        if let GridMode::Knn { k, covered2 } = mode
                            && !use_tree
                        {
                            // The k nearest candidates are the k nearest overall when the k-th
                            // lies within the radius the 27 cells are guaranteed to cover.
                            keys.clear();
                            keys.extend(cand.iter().zip(&cand_idx).map(|(p, &i)| {
                                ((((p - q).norm_squared()).to_bits() as u64) << 32) | i as u64
                            }));
                            keys.select_nth_unstable(k - 1);
                            keys.truncate(k);
                            let kth = keys.iter().copied().max().unwrap_or(0);
                            if f32::from_bits((kth >> 32) as u32) <= covered2 {
                                if sorted {
                                    keys.sort_unstable();
                                }
                                idx.extend(keys.iter().map(|&k| k as u32));
                                d2s.extend(keys.iter().map(|&k| f32::from_bits((k >> 32) as u32)));
                                counts.push(keys.len() as u32);
                                continue;
                            }
                        }
                        if use_tree || matches!(mode, GridMode::Knn { .. }) {
                            match mode {
                                GridMode::Within { .. } => tree.hybrid(q, radius, max_nn, &mut buf),
                                GridMode::Knn { k, .. } => tree.knn(q, k, &mut buf),
                            }
                            idx.extend(buf.iter().map(|n| n.index as u32));
                            d2s.extend(buf.iter().map(|n| n.dist2));
                            counts.push(buf.len() as u32);
                            continue;
                        }
                        // Branch-free filter: write every candidate, advance on a hit.
                        keys.clear();
                        keys.resize(cand.len(), 0);
                        let mut len = 0usize;
                        for (p, &i) in cand.iter().zip(&cand_idx) {
                            // The expression BruteForce uses, so distances match bit for bit.
                            let d2 = (p - q).norm_squared();
                            // Non-negative floats order like their bit patterns.
                            keys[len] = ((d2.to_bits() as u64) << 32) | i as u64;
                            len += (d2 <= r2) as usize;
                        }
                        keys.truncate(len);
                        if keys.len() > max_nn {
                            keys.select_nth_unstable(max_nn - 1);
                            keys.truncate(max_nn);
                        }
                        if sorted {
                            keys.sort_unstable();
                        }
                        idx.extend(keys.iter().map(|&k| k as u32));
                        d2s.extend(keys.iter().map(|&k| f32::from_bits((k >> 32) as u32)));
                        counts.push(keys.len() as u32);
                    }
                }
                (idx, d2s, counts)
            })
            .collect();
        let mut slot = vec![0u32; queries.len()];
        for (pos, &(_, qi)) in order.iter().enumerate() {
            slot[qi as usize] = pos as u32;
        }
        NeighborLists::from_parts(parts, Some(slot))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn radius_grid_nearest_within() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
        let pts: Vec<Point3f> = (0..3000)
            .map(|_| {
                Point3f::new(
                    rng.random_range(0.0..0.1),
                    rng.random_range(0.0..0.1),
                    rng.random_range(0.0..0.02),
                )
            })
            .collect();
        let queries: Vec<Point3f> = (0..500)
            .map(|_| {
                Point3f::new(
                    rng.random_range(-0.01..0.11),
                    rng.random_range(-0.01..0.11),
                    rng.random_range(-0.01..0.03),
                )
            })
            .collect();
        let tree = KdTree::new(&pts).unwrap();
        let grid = tree.radius_grid(0.005);
        for r in [0.002f32, 0.005, 0.02] {
            let got = grid.nearest_within(&queries, r);
            for (q, g) in queries.iter().zip(&got) {
                let expected = tree.nearest(q).filter(|n| n.dist2 <= r * r);
                assert_eq!(*g, expected);
            }
            let lists = grid.neighbor_lists(&queries, r, 7);
            assert_eq!(
                lists,
                lists_per_query(
                    &tree,
                    &queries,
                    Search::Hybrid {
                        radius: r,
                        max_nn: 7
                    }
                )
            );
        }
    }

    #[test]
    fn cell_list_equals_per_query_search() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(4);
        let mut pts: Vec<Point3f> = (0..4000)
            .map(|_| {
                Point3f::new(
                    (rng.random_range(0..60) as f32) * 0.002,
                    (rng.random_range(0..60) as f32) * 0.002,
                    rng.random_range(0.0..0.01),
                )
            })
            .collect();
        pts.push(Point3f::new(f32::NAN, 0.0, 0.0));
        pts.extend(pts[..50].to_vec()); // duplicates
        for far in [false, true] {
            if far {
                // A far outlier blows up the grid extent: sparse (binary-search) cell lookup.
                pts.push(Point3f::new(5.0, 5.0, 5.0));
            }
            let tree = KdTree::new(&pts).unwrap();
            let bf = BruteForce::new(&pts);
            let mut queries = pts.clone();
            queries.push(Point3f::new(5.0, 5.0, 5.0)); // far outside
            queries.push(Point3f::new(-0.004, 0.05, 0.0)); // just outside
            for search in [
                Search::Radius(0.004),
                Search::Radius(0.01),
                Search::Hybrid {
                    radius: 0.006,
                    max_nn: 10,
                },
                Search::Hybrid {
                    radius: 0.02,
                    max_nn: 30,
                },
                Search::Hybrid {
                    radius: 0.5,
                    max_nn: 12,
                },
                Search::Knn(7),
            ] {
                let fast = tree.neighbor_lists(&queries, search);
                // The kd-tree's own per-query answers equal BruteForce (property-tested); check
                // BruteForce directly on a subset to keep the test quick.
                let reference = lists_per_query(&tree, &queries, search);
                assert_eq!(fast, reference, "{search:?}");
                let sets = tree.neighbor_sets(&queries, search);
                for q in 0..queries.len() {
                    let (a, da) = fast.get(q);
                    let (b, db) = sets.get(q);
                    let mut x: Vec<(u32, u32)> =
                        a.iter().zip(da).map(|(&i, d)| (i, d.to_bits())).collect();
                    let mut y: Vec<(u32, u32)> =
                        b.iter().zip(db).map(|(&i, d)| (i, d.to_bits())).collect();
                    x.sort_unstable();
                    y.sort_unstable();
                    assert_eq!(x, y, "{search:?}");
                }
                let sub: Vec<Point3f> = queries.iter().step_by(17).copied().collect();
                assert_eq!(
                    tree.neighbor_lists(&sub, search),
                    bf.neighbor_lists(&sub, search),
                    "{search:?}"
                );
            }
        }
    }
}
