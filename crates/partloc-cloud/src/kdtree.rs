//! kd-tree nearest-neighbour index (kiddo 6, immutable tree) with exact, deterministic results.
//!
//! kiddo orders results by its own distance only, so equal distances come back in tree order,
//! and its distance arithmetic is free to differ from ours by a few ulp (SIMD paths). To return
//! *exactly* what [`BruteForce`](partloc_core::knn::BruteForce) returns, every candidate's
//! squared distance is recomputed here as `(p - q).norm_squared()` in `f32` (the same
//! expression as `BruteForce`), radius bounds passed to kiddo are inflated by a relative margin
//! far above any rounding difference, and the final filter and sort use our distances with ties
//! broken by the smaller index. For k-nearest queries, `k + 1` candidates are fetched: when the
//! `(k+1)`-th is clearly farther than the `k`-th the answer is complete; otherwise (ties or
//! near-ties at the boundary, e.g. duplicate points) all points up to the `k`-th distance are
//! collected with a radius query and the smallest `k` by (distance, index) are kept.
//!
//! Semantics match Open3D's `KDTreeFlann` (`SearchKNN`, `SearchRadius` with inclusive radius,
//! `SearchHybrid`) and PCL's `KdTreeFLANN` except for the deterministic tie order.

use std::num::NonZeroUsize;
use std::sync::OnceLock;

use kiddo::SquaredEuclidean;
use partloc_core::Point3f;
use partloc_core::knn::{NearestNeighbors, Neighbor, sort_neighbors};

use crate::CloudError;

type Tree = kiddo::ImmutableKdTree<f32, 3>;

/// Relative margin between kiddo's and our squared distance: rounding differences are a few
/// ulp (~1e-7 relative); 1e-5 leaves two orders of magnitude of headroom.
const REL_MARGIN: f32 = 1.0e-5;

/// Hybrid searches with at most this many neighbours use the bounded k-nearest search; larger
/// ones scan the ball first.
const HYBRID_SCAN_MIN_NN: usize = 8;

/// A kd-tree over a slice of points. Non-finite points are skipped at build time (they are
/// never returned), but indices always refer to the slice the tree was built from.
pub struct KdTree {
    tree: Option<Tree>,
    /// Finite points in original order (compacted).
    points: Vec<Point3f>,
    /// Original index of each compacted point; `None` when every point was finite (identity).
    original: Option<Vec<u32>>,
    /// Length of the slice the tree was built from.
    len: usize,
    /// The exact nearest-point tree, built on the first [`NearestNeighbors::nearest`] call.
    exact: OnceLock<ExactTree>,
}

impl std::fmt::Debug for KdTree {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KdTree")
            .field("len", &self.len)
            .field("finite", &self.points.len())
            .finish()
    }
}

fn is_finite(p: &Point3f) -> bool {
    p.x.is_finite() && p.y.is_finite() && p.z.is_finite()
}

fn inflate(r2: f32) -> f32 {
    r2 * (1.0 + REL_MARGIN) + f32::MIN_POSITIVE
}

impl KdTree {
    /// Builds the tree. Fails only for more than `u32::MAX` points.
    pub fn new(points: &[Point3f]) -> Result<KdTree, CloudError> {
        if points.len() > u32::MAX as usize {
            return Err(CloudError::KdTreeBuild {
                points: points.len(),
                message: "more than u32::MAX points".into(),
            });
        }
        let all_finite = points.iter().all(is_finite);
        let (compact, original) = if all_finite {
            (points.to_vec(), None)
        } else {
            let mut compact = Vec::with_capacity(points.len());
            let mut original = Vec::with_capacity(points.len());
            for (i, p) in points.iter().enumerate() {
                if is_finite(p) {
                    compact.push(*p);
                    original.push(i as u32);
                }
            }
            (compact, Some(original))
        };
        let tree = if compact.is_empty() {
            None
        } else {
            // Point3<f32> is not layout-guaranteed as [f32; 3] without unsafe; copy once.
            let coords: Vec<[f32; 3]> = compact.iter().map(|p| [p.x, p.y, p.z]).collect();
            Some(
                Tree::new_from_slice(&coords).map_err(|e| CloudError::KdTreeBuild {
                    points: points.len(),
                    message: e.to_string(),
                })?,
            )
        };
        Ok(KdTree {
            tree,
            points: compact,
            original,
            len: points.len(),
            exact: OnceLock::new(),
        })
    }

    /// Number of finite (searchable) points.
    pub fn finite_len(&self) -> usize {
        self.points.len()
    }

    /// The finite points in original order (the tree's compact numbering).
    pub(crate) fn finite_points(&self) -> &[Point3f] {
        &self.points
    }

    /// Original index of compact point `compact`.
    #[inline]
    pub(crate) fn original_index(&self, compact: u32) -> u32 {
        match &self.original {
            Some(o) => o[compact as usize],
            None => compact,
        }
    }

    #[inline]
    fn orig(&self, compact: usize) -> usize {
        match &self.original {
            Some(o) => o[compact] as usize,
            None => compact,
        }
    }

    #[inline]
    fn neighbor(&self, compact: usize, query: &Point3f) -> Neighbor {
        Neighbor {
            index: self.orig(compact),
            dist2: (self.points[compact] - query).norm_squared(),
        }
    }

    /// Every point with our `dist2 <= r2` (unsorted) appended to `out`.
    fn collect_within(&self, tree: &Tree, query: &Point3f, r2: f32, out: &mut Vec<Neighbor>) {
        if r2.is_infinite() {
            for c in 0..self.points.len() {
                let n = self.neighbor(c, query);
                if n.dist2.is_finite() {
                    out.push(n);
                }
            }
            return;
        }
        let q = [query.x, query.y, query.z];
        tree.query(&q)
            .within::<SquaredEuclidean<f32>>(inflate(r2))
            .unsorted()
            .visit(|r| {
                let n = self.neighbor(r.item as usize, query);
                if n.dist2 <= r2 {
                    out.push(n);
                }
            });
    }

    /// The at most `k` nearest points with `dist2 <= r2`, sorted (`r2` may be infinite).
    fn knn_bounded(&self, query: &Point3f, k: usize, r2: f32, out: &mut Vec<Neighbor>) {
        out.clear();
        let Some(tree) = &self.tree else { return };
        if k == 0 || r2.is_nan() || !is_finite(query) {
            return;
        }
        if k >= self.points.len() {
            self.collect_within(tree, query, r2, out);
            sort_neighbors(out);
            out.truncate(k);
            return;
        }
        let q = [query.x, query.y, query.z];
        let fetch = NonZeroUsize::MIN.saturating_add(k); // k + 1 candidates
        let candidates = if r2.is_infinite() {
            tree.query(&q)
                .nearest_n::<SquaredEuclidean<f32>>(fetch)
                .execute()
        } else {
            tree.query(&q)
                .nearest_n::<SquaredEuclidean<f32>>(fetch)
                .within(inflate(r2))
                .execute()
        };
        out.extend(
            candidates
                .iter()
                .map(|r| self.neighbor(r.item as usize, query))
                .filter(|n| n.dist2.is_finite()),
        );
        sort_neighbors(out);
        if out.len() <= k {
            // Everything kiddo could see within the (inflated) bound: complete.
            out.retain(|n| n.dist2 <= r2);
            return;
        }
        let dk = out[k - 1].dist2;
        let dk1 = out[k].dist2;
        if dk1 * (1.0 - 2.0 * REL_MARGIN) > dk {
            // Clear gap: any point outside the candidates is farther than the k-th.
            out.truncate(k);
            out.retain(|n| n.dist2 <= r2);
            return;
        }
        // Tie or near-tie at the boundary: the true k nearest all have dist2 <= dk.
        let bound = dk.min(r2);
        out.clear();
        self.collect_within(tree, query, bound, out);
        sort_neighbors(out);
        out.truncate(k);
    }
}

impl KdTree {
    /// The nearest point through the general bounded k-nearest search (`k = 1`): the previous
    /// implementation of [`NearestNeighbors::nearest`], kept as the fallback for distances that
    /// overflow and as the baseline of the benchmarks.
    #[doc(hidden)]
    pub fn nearest_via_knn(&self, query: &Point3f) -> Option<Neighbor> {
        let mut out = Vec::with_capacity(2);
        self.knn_bounded(query, 1, f32::INFINITY, &mut out);
        out.first().copied()
    }
}

impl NearestNeighbors for KdTree {
    fn len(&self) -> usize {
        self.len
    }

    fn nearest(&self, query: &Point3f) -> Option<Neighbor> {
        if self.points.is_empty() || !is_finite(query) {
            return None;
        }
        let exact = self
            .exact
            .get_or_init(|| ExactTree::new(&self.points, self.original.as_deref()));
        exact.nearest(query).map(|(index, dist2)| Neighbor {
            index: index as usize,
            dist2,
        })
    }

    fn knn(&self, query: &Point3f, k: usize, out: &mut Vec<Neighbor>) {
        self.knn_bounded(query, k, f32::INFINITY, out);
    }

    fn within_radius(&self, query: &Point3f, radius: f32, out: &mut Vec<Neighbor>) {
        out.clear();
        let r2 = radius * radius;
        let Some(tree) = &self.tree else { return };
        if r2.is_nan() || !is_finite(query) {
            return;
        }
        self.collect_within(tree, query, r2, out);
        sort_neighbors(out);
    }

    fn hybrid(&self, query: &Point3f, radius: f32, max_nn: usize, out: &mut Vec<Neighbor>) {
        let r2 = radius * radius;
        out.clear();
        let Some(tree) = &self.tree else { return };
        if max_nn == 0 || r2.is_nan() || !is_finite(query) {
            return;
        }
        if max_nn <= HYBRID_SCAN_MIN_NN || r2.is_infinite() {
            self.knn_bounded(query, max_nn, r2, out);
            return;
        }
        // Typical use (normals, FPFH): the radius holds about max_nn points, and an unsorted
        // radius scan plus a partial sort beats a bounded k-nearest search by ~3x. When the
        // ball turns out to hold far more points, fall back to the k-nearest search.
        let cap = max_nn.saturating_mul(4).saturating_add(64);
        let q = [query.x, query.y, query.z];
        let mut seen = 0usize;
        let mut overflow = false;
        for r in tree
            .query(&q)
            .within::<SquaredEuclidean<f32>>(inflate(r2))
            .unsorted()
            .iter()
        {
            seen += 1;
            if seen > cap {
                overflow = true;
                break;
            }
            let n = self.neighbor(r.item as usize, query);
            if n.dist2 <= r2 {
                out.push(n);
            }
        }
        if overflow {
            self.knn_bounded(query, max_nn, r2, out);
            return;
        }
        if out.len() > max_nn {
            out.select_nth_unstable_by(max_nn - 1, |a, b| {
                a.dist2.total_cmp(&b.dist2).then(a.index.cmp(&b.index))
            });
            out.truncate(max_nn);
        }
        sort_neighbors(out);
    }
}

/// Points per leaf of [`ExactTree`] (about; leaves hold `n / 2^depth` points).
const EXACT_LEAF: usize = 16;

/// One split of [`ExactTree`]: points of the left child have `coord[axis] <= split`, those of
/// the right child `>= split`.
#[derive(Clone, Copy)]
struct Split {
    value: f32,
    axis: u32,
}

/// A small kd-tree for exact nearest-point queries in one pass.
///
/// kiddo's `nearest_one` ranks by its own distance and keeps one of several equal points, so
/// using it exactly needs a second (radius) search for ties; this tree instead compares our
/// own `f32` distance with the `(distance, original index)` order of `BruteForce` in the
/// leaves, and prunes a subtree only when its lower bound exceeds [`inflate`]`(best)`, so that
/// no point tied with (or, by rounding, below) the best is ever skipped.
///
/// Layout: a complete binary tree of `2^depth` leaves in heap order (node 1 is the root, the
/// children of `i` are `2i` and `2i + 1`, leaf `j` is node `2^depth + j`); the median split on
/// the axis of largest extent; leaf points stored by coordinate (structure of arrays) in leaf
/// order with their original indices.
struct ExactTree {
    /// `splits[i]` for inner node `i` (`splits[0]` unused).
    splits: Vec<Split>,
    /// Points of leaf `j` are `leaf_start[j]..leaf_start[j + 1]`.
    leaf_start: Vec<u32>,
    xs: Vec<f32>,
    ys: Vec<f32>,
    zs: Vec<f32>,
    index: Vec<u32>,
    /// Number of leaves (a power of two).
    leaves: usize,
}

impl ExactTree {
    /// `points` are finite; `original` maps them to original indices (identity when `None`).
    fn new(points: &[Point3f], original: Option<&[u32]>) -> ExactTree {
        let leaves = points.len().div_ceil(EXACT_LEAF).max(1).next_power_of_two();
        let mut order: Vec<u32> = (0..points.len() as u32).collect();
        let mut splits = vec![
            Split {
                value: 0.0,
                axis: 0
            };
            leaves
        ];
        let mut leaf_start = vec![0u32; leaves + 1];
        // Iterative build: (node, start, end) ranges of `order`.
        let mut stack = vec![(1usize, 0usize, points.len())];
        while let Some((node, lo, hi)) = stack.pop() {
            if node >= leaves {
                leaf_start[node - leaves] = lo as u32;
                leaf_start[node - leaves + 1] = hi as u32;
                continue;
            }
            let range = &mut order[lo..hi];
            let axis = widest_axis(points, range);
            let mid = range.len() / 2;
            let value = if range.is_empty() {
                0.0
            } else {
                let coord = |i: &u32| points[*i as usize][axis];
                range.select_nth_unstable_by(mid, |a, b| coord(a).total_cmp(&coord(b)));
                coord(&range[mid])
            };
            splits[node] = Split {
                value,
                axis: axis as u32,
            };
            stack.push((2 * node + 1, lo + mid, hi));
            stack.push((2 * node, lo, lo + mid));
        }
        let pick = |f: fn(&Point3f) -> f32| order.iter().map(|&i| f(&points[i as usize])).collect();
        ExactTree {
            splits,
            leaf_start,
            xs: pick(|p| p.x),
            ys: pick(|p| p.y),
            zs: pick(|p| p.z),
            index: order
                .iter()
                .map(|&i| original.map_or(i, |o| o[i as usize]))
                .collect(),
            leaves,
        }
    }

    /// The nearest point by (our `f32` squared distance, original index): `(index, dist2)`;
    /// `None` when every distance overflows. `query` is finite.
    fn nearest(&self, query: &Point3f) -> Option<(u32, f32)> {
        let q = [query.x, query.y, query.z];
        let mut best = (f32::INFINITY, u32::MAX);
        self.search(1, &q, [0.0; 3], &mut best);
        best.0.is_finite().then_some((best.1, best.0))
    }

    /// Depth-first search of `node`, whose points are at least `sum(off2)` (per-axis squared
    /// offsets of the query from the node's cell) from the query.
    fn search(&self, node: usize, q: &[f32; 3], off2: [f32; 3], best: &mut (f32, u32)) {
        if node >= self.leaves {
            self.scan_leaf(node - self.leaves, q, best);
            return;
        }
        let Split { value, axis } = self.splits[node];
        let axis = axis as usize;
        let diff = q[axis] - value;
        let (near, far) = if diff < 0.0 {
            (2 * node, 2 * node + 1)
        } else {
            (2 * node + 1, 2 * node)
        };
        self.search(near, q, off2, best);
        let mut far_off2 = off2;
        far_off2[axis] = off2[axis].max(diff * diff);
        let bound = far_off2[0] + far_off2[1] + far_off2[2];
        // Only a bound clearly above the best may prune: points tied with the best (smaller
        // index wins) must still be seen; see `inflate`.
        if bound <= inflate(best.0) {
            self.search(far, q, far_off2, best);
        }
    }

    #[inline]
    fn scan_leaf(&self, leaf: usize, q: &[f32; 3], best: &mut (f32, u32)) {
        let lo = self.leaf_start[leaf] as usize;
        let hi = self.leaf_start[leaf + 1] as usize;
        let (xs, ys, zs, index) = (
            &self.xs[lo..hi],
            &self.ys[lo..hi],
            &self.zs[lo..hi],
            &self.index[lo..hi],
        );
        for i in 0..index.len() {
            let d = dist2(xs[i], ys[i], zs[i], q);
            if d < best.0 || (d == best.0 && index[i] < best.1) {
                *best = (d, index[i]);
            }
        }
    }
}

/// Our squared distance, bit for bit `(p - q).norm_squared()` of nalgebra (for 3-vectors
/// `0 + ((x*x + y*y) + z*z)`, and `0 + s == s` for `s >= 0`).
#[inline(always)]
fn dist2(px: f32, py: f32, pz: f32, q: &[f32; 3]) -> f32 {
    let dx = px - q[0];
    let dy = py - q[1];
    let dz = pz - q[2];
    dx * dx + dy * dy + dz * dz
}

/// The axis along which the points of `range` spread the most (0 for an empty range).
fn widest_axis(points: &[Point3f], range: &[u32]) -> usize {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for &i in range {
        let p = &points[i as usize];
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let extent = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
    let mut axis = 0;
    for a in 1..3 {
        if extent[a] > extent[axis] {
            axis = a;
        }
    }
    axis
}

#[cfg(test)]
mod tests {
    use super::*;
    use partloc_core::knn::BruteForce;

    #[test]
    fn empty_and_all_nan() {
        let t = KdTree::new(&[]).unwrap();
        assert!(t.nearest(&Point3f::origin()).is_none());
        let t = KdTree::new(&[Point3f::new(f32::NAN, 0.0, 0.0)]).unwrap();
        assert_eq!(t.len(), 1);
        assert!(t.nearest(&Point3f::origin()).is_none());
        let mut out = vec![];
        t.within_radius(&Point3f::origin(), 10.0, &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn skips_non_finite_and_keeps_original_indices() {
        let pts = vec![
            Point3f::new(f32::NAN, 0.0, 0.0),
            Point3f::new(1.0, 0.0, 0.0),
            Point3f::new(f32::INFINITY, 0.0, 0.0),
            Point3f::new(0.5, 0.0, 0.0),
        ];
        let t = KdTree::new(&pts).unwrap();
        assert_eq!(t.finite_len(), 2);
        let n = t.nearest(&Point3f::origin()).unwrap();
        assert_eq!(n.index, 3);
        let mut out = vec![];
        t.knn(&Point3f::origin(), 5, &mut out);
        let idx: Vec<usize> = out.iter().map(|n| n.index).collect();
        assert_eq!(idx, vec![3, 1]);
    }

    #[test]
    fn ties_broken_by_index_like_brute_force() {
        // Eight corners of a cube around the query: all at the same distance.
        let mut pts = vec![];
        for i in 0..8 {
            let s = |b: i32| if i & b != 0 { 1.0 } else { -1.0 };
            pts.push(Point3f::new(s(1), s(2), s(4)));
        }
        pts.extend(pts.clone()); // duplicates
        let t = KdTree::new(&pts).unwrap();
        let bf = BruteForce::new(&pts);
        let (mut a, mut b) = (vec![], vec![]);
        for k in 0..=17 {
            t.knn(&Point3f::origin(), k, &mut a);
            bf.knn(&Point3f::origin(), k, &mut b);
            assert_eq!(a, b, "k = {k}");
        }
    }
}
