//! kd-tree nearest-neighbour index with exact, deterministic results.
//!
//! Every query returns *exactly* what [`BruteForce`](partloc_core::knn::BruteForce) returns:
//! our `f32` squared distance `(p - q).norm_squared()`, neighbours ordered by (distance,
//! index), non-finite points never returned. The index (`ExactTree`, below) is a balanced
//! kd-tree of small leaves (median splits on the widest axis, Friedman, Bentley & Finkel 1977,
//! "An algorithm for finding best matches in logarithmic expected time") that computes that
//! same distance in its leaves and keeps candidates in that same order, so one depth-first
//! pass gives the exact answer, ties and duplicates included: a cell is pruned only when its
//! lower bound exceeds `inflate(limit)`, which by the rounding argument at `inflate`
//! means every point in it has a distance strictly above the current limit (the best so far
//! for `nearest`, the `k`-th best or the radius for the others), so no point that could enter
//! or tie is skipped. `nearest` and k-nearest with `k <= EXACT_KNN_MAX` allocate nothing.
//!
//! The previous implementation (kiddo 6's immutable tree ranks by its own distance, whose
//! SIMD arithmetic may differ from ours by a few ulp, so it fetched `k + 1` candidates,
//! recomputed our distances and ran a radius search on ties) is kept as the `*_via_kiddo`
//! methods: the baseline of `benches/kdtree_nearest.rs` (the exact tree is 1.3-3x faster) and
//! a second reference in the property tests.
//!
//! Semantics match Open3D's `KDTreeFlann` (`SearchKNN`, `SearchRadius` with inclusive radius,
//! `SearchHybrid`) and PCL's `KdTreeFLANN` except for the deterministic tie order.

use rayon::prelude::*;
use std::num::NonZeroUsize;
use std::sync::OnceLock;

use kiddo::SquaredEuclidean;
use partloc_core::Point3f;
use partloc_core::knn::{NearestNeighbors, Neighbor, sort_neighbors};

use crate::CloudError;

type Tree = kiddo::ImmutableKdTree<f32, 3>;

/// Relative margin for pruning and for kiddo radius bounds: rounding differences between a
/// cell's lower bound (or kiddo's distance) and our distance are a few ulp (~1e-7 relative);
/// 1e-5 leaves two orders of magnitude of headroom.
const REL_MARGIN: f32 = 1.0e-5;

/// A kd-tree over a slice of points. Non-finite points are skipped at build time (they are
/// never returned), but indices always refer to the slice the tree was built from.
///
/// The search tree is built on the first query, so a `KdTree` that only feeds the cell-list
/// engines ([`BatchNeighbors`](crate::BatchNeighbors)) never builds it.
pub struct KdTree {
    /// kiddo tree, only for the `*_via_kiddo` baselines, built on first use; `None` when there
    /// is no finite point (or its build failed: then those searches scan).
    kiddo: OnceLock<Option<Tree>>,
    /// Finite points in original order (compacted).
    points: Vec<Point3f>,
    /// Original index of each compacted point; `None` when every point was finite (identity).
    original: Option<Vec<u32>>,
    /// Length of the slice the tree was built from.
    len: usize,
    /// The search tree of every query, built on first use.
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

/// `r2` raised by [`REL_MARGIN`] and the smallest normal float, for bounds that must not
/// exclude a point whose distance is `<= r2` by our arithmetic.
///
/// Exactness of `ExactTree` pruning: a cell's bound `b = fl(fl(o_x + o_y) + o_z)` sums, per
/// axis, the largest `fl(fl(q - s)^2)` over the splits `s` the cell lies beyond (0 for none).
/// A point `p` of the cell satisfies `|p_a - q_a| >= |q_a - s|` in exact arithmetic on each
/// such axis, and rounding to nearest is monotone (and symmetric), so each term of our
/// `d(p) = fl(fl(fl(dx^2) + fl(dy^2)) + fl(dz^2))` is at least the matching term of `b`, and,
/// summed in the same order, `d(p) >= b` holds in `f32` itself, subnormals and overflow
/// included. Pruning when `b > inflate(L) >= L` therefore skips only points with
/// `d(p) > L`: never one that could enter the result or tie with its last element. The margin
/// is not needed by that argument; it keeps pruning safe should the two sums ever be written
/// differently (then they differ by a few ulp: 5 roundings each, `u = 2^-24`, far below
/// `1e-5`), and it is the bound kiddo radius searches need (its SIMD distance is not ours).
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
        Ok(KdTree {
            kiddo: OnceLock::new(),
            points: compact,
            original,
            len: points.len(),
            exact: OnceLock::new(),
        })
    }

    /// [`KdTree::new`] with the search tree built now, on rayon's threads (the nodes of one
    /// level of the tree are split side by side; the same tree as a lazy build). For a tree
    /// that is queried at all, and first from parallel loops: a lazy build runs serially
    /// inside the first query while the loop's other threads wait for it.
    ///
    /// Not to be called from inside a `OnceLock` initializer: while it waits for a stolen
    /// half, its thread may run other queued work that re-enters that initializer.
    pub fn new_built(points: &[Point3f]) -> Result<KdTree, CloudError> {
        let tree = KdTree::new(points)?;
        let exact = ExactTree::build(&tree.points, tree.original.as_deref(), true);
        // Freshly made: the cell is empty, so this cannot fail.
        let _ = tree.exact.set(exact);
        Ok(tree)
    }

    /// The kiddo tree, built on first use; `None` without finite points. kiddo's immutable
    /// build fails only when the item indices overflow `u32`, which `new` rules out; should it
    /// fail anyway, the searches that use it scan all points instead (same results).
    fn kiddo(&self) -> Option<&Tree> {
        self.kiddo
            .get_or_init(|| {
                if self.points.is_empty() {
                    return None;
                }
                // Point3<f32> is not layout-guaranteed as [f32; 3] without unsafe; copy once.
                let coords: Vec<[f32; 3]> = self.points.iter().map(|p| [p.x, p.y, p.z]).collect();
                // Serial: see `exact` on building inside the `OnceLock`.
                Tree::builder()
                    .with_serial_construction()
                    .build_from_slice(&coords)
                    .ok()
            })
            .as_ref()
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
    fn collect_within(&self, query: &Point3f, r2: f32, out: &mut Vec<Neighbor>) {
        // An infinite radius takes everything: scan (without building the kiddo tree).
        let tree = if r2.is_infinite() { None } else { self.kiddo() };
        let Some(tree) = tree else {
            for c in 0..self.points.len() {
                let n = self.neighbor(c, query);
                if n.dist2 <= r2 && n.dist2.is_finite() {
                    out.push(n);
                }
            }
            return;
        };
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

    /// The search tree, built on first use. The build is serial on purpose: a rayon build
    /// inside `get_or_init` could, while waiting for a stolen half, run a queued query of the
    /// caller's own parallel loop on the same thread, re-enter this `OnceLock` and deadlock.
    fn exact(&self) -> &ExactTree {
        self.exact
            .get_or_init(|| ExactTree::build(&self.points, self.original.as_deref(), false))
    }

    /// The at most `k` nearest points with `dist2 <= r2`, sorted (`r2` may be infinite).
    fn knn_bounded(&self, query: &Point3f, k: usize, r2: f32, out: &mut Vec<Neighbor>) {
        out.clear();
        if self.points.is_empty() || k == 0 || r2.is_nan() || !is_finite(query) {
            return;
        }
        if k <= EXACT_KNN_MAX {
            self.exact().knn_within(query, k, r2, out);
        } else {
            self.exact().knn_many_within(query, k, r2, out);
        }
    }

    /// [`Self::knn_bounded`] through kiddo: `k + 1` candidates, and a radius search when the
    /// `k`-th and `(k+1)`-th are (nearly) tied.
    fn knn_bounded_kiddo(&self, query: &Point3f, k: usize, r2: f32, out: &mut Vec<Neighbor>) {
        out.clear();
        if self.points.is_empty() || k == 0 || r2.is_nan() || !is_finite(query) {
            return;
        }
        let tree = if k >= self.points.len() {
            None
        } else {
            self.kiddo()
        };
        let Some(tree) = tree else {
            self.collect_within(query, r2, out);
            sort_neighbors(out);
            out.truncate(k);
            return;
        };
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
        self.collect_within(query, bound, out);
        sort_neighbors(out);
        out.truncate(k);
    }
}

impl KdTree {
    /// [`NearestNeighbors::hybrid`] through kiddo (the previous implementation), kept as the
    /// baseline of the benchmarks and tests.
    #[doc(hidden)]
    pub fn hybrid_via_kiddo(
        &self,
        query: &Point3f,
        radius: f32,
        max_nn: usize,
        out: &mut Vec<Neighbor>,
    ) {
        let r2 = radius * radius;
        out.clear();
        if self.points.is_empty() || max_nn == 0 || r2.is_nan() || !is_finite(query) {
            return;
        }
        // Up to 8 neighbours kiddo's bounded k-nearest search, beyond a ball scan.
        let tree = if max_nn <= 8 || r2.is_infinite() {
            None
        } else {
            self.kiddo()
        };
        let Some(tree) = tree else {
            self.knn_bounded_kiddo(query, max_nn, r2, out);
            return;
        };
        // Larger neighbourhoods (FPFH: 100): when the radius holds about max_nn points, an
        // unsorted radius scan plus a partial sort beats kiddo's bounded k-nearest search by
        // ~3x. When the ball turns out to hold far more points, fall back to the k-nearest
        // search.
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
            self.knn_bounded_kiddo(query, max_nn, r2, out);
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

    /// [`NearestNeighbors::within_radius`] through kiddo (the previous implementation), kept
    /// as the baseline of the benchmarks and tests.
    #[doc(hidden)]
    pub fn within_radius_via_kiddo(&self, query: &Point3f, radius: f32, out: &mut Vec<Neighbor>) {
        out.clear();
        let r2 = radius * radius;
        if self.points.is_empty() || r2.is_nan() || !is_finite(query) {
            return;
        }
        self.collect_within(query, r2, out);
        sort_neighbors(out);
    }

    /// [`NearestNeighbors::nearest`] through kiddo (2 candidates, a tie check, a `Vec` per
    /// call): the previous implementation, kept as the baseline of the benchmarks and tests.
    #[doc(hidden)]
    pub fn nearest_via_kiddo(&self, query: &Point3f) -> Option<Neighbor> {
        let mut out = Vec::with_capacity(2);
        self.knn_bounded_kiddo(query, 1, f32::INFINITY, &mut out);
        out.first().copied()
    }

    /// [`NearestNeighbors::knn`] through kiddo for every `k` (the previous implementation),
    /// kept as the baseline of the benchmarks and tests.
    #[doc(hidden)]
    pub fn knn_via_kiddo(&self, query: &Point3f, k: usize, out: &mut Vec<Neighbor>) {
        self.knn_bounded_kiddo(query, k, f32::INFINITY, out);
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
        self.exact().nearest(query).map(|(index, dist2)| Neighbor {
            index: index as usize,
            dist2,
        })
    }

    fn nearest_within(&self, query: &Point3f, max_dist2: f32) -> Option<Neighbor> {
        if self.points.is_empty() || !is_finite(query) || max_dist2.is_nan() {
            return None;
        }
        self.exact()
            .nearest_within(query, max_dist2)
            .map(|(index, dist2)| Neighbor {
                index: index as usize,
                dist2,
            })
    }

    fn any_within(&self, query: &Point3f, max_dist2: f32) -> bool {
        !self.points.is_empty()
            && is_finite(query)
            && !max_dist2.is_nan()
            && self.exact().any_within(query, max_dist2)
    }

    fn knn(&self, query: &Point3f, k: usize, out: &mut Vec<Neighbor>) {
        self.knn_bounded(query, k, f32::INFINITY, out);
    }

    fn within_radius(&self, query: &Point3f, radius: f32, out: &mut Vec<Neighbor>) {
        out.clear();
        let r2 = radius * radius;
        if self.points.is_empty() || r2.is_nan() || !is_finite(query) {
            return;
        }
        // The exact tree: 1.3-1.6x kiddo's radius search plus our distance check (3 mm on
        // 20k / 300k-point surfaces).
        self.exact().within(query, r2, out);
        sort_neighbors(out);
    }

    fn hybrid(&self, query: &Point3f, radius: f32, max_nn: usize, out: &mut Vec<Neighbor>) {
        // The exact tree's bounded k-nearest search: about 2x kiddo's ball scan for 3 mm / 30
        // on a 300k-point surface.
        self.knn_bounded(query, max_nn, radius * radius, out);
    }
}

/// Most points per leaf of [`ExactTree`].
const EXACT_LEAF: usize = 16;

/// Fewest points one task of a parallel build splits.
const PARALLEL_SPLIT_ITEMS: usize = 8192;

/// k-nearest searches with at most this many neighbours keep them in a sorted array; larger
/// ones buffer candidates and select.
const EXACT_KNN_MAX: usize = 32;

/// One split of [`ExactTree`]: points of the left child have `coord[axis] <= split`, those of
/// the right child `>= split`.
#[derive(Clone, Copy)]
struct Split {
    value: f32,
    axis: u32,
}

/// The kd-tree behind every [`KdTree`] query: exact results in one pass (see the module doc).
///
/// kiddo's `nearest_one`, for comparison, ranks by its own distance and keeps one of several
/// equal points, so using it exactly needs a second (radius) search for ties; this tree
/// compares our own `f32` distance in the `(distance, original index)` order of `BruteForce`
/// in the leaves, and prunes a cell only when its lower bound exceeds [`inflate`]`(limit)`.
///
/// Layout: a complete binary tree of `L = 2^depth` leaves in heap order (node 1 is the root,
/// the children of `i` are `2i` and `2i + 1`, leaf `j` is node `L + j`); leaf `j` holds the
/// points `j n / L .. (j + 1) n / L` (at most [`EXACT_LEAF`]) of the points stored in leaf
/// order, so that its bounds need no lookup; splits are medians on the axis of largest extent.
struct ExactTree {
    /// `splits[i]` for inner node `i` (`splits[0]` unused).
    splits: Vec<Split>,
    /// Coordinates in leaf order (contiguous per leaf: one or a few cache lines).
    coords: Vec<[f32; 3]>,
    /// Original index of each point of `coords` (read only when a point may become the best).
    index: Vec<u32>,
    /// Number of leaves (a power of two).
    leaves: usize,
    /// `leaves == 2^depth`.
    depth: u32,
}

impl ExactTree {
    /// `points` are finite; `original` maps them to original indices (identity when `None`).
    /// `parallel`: the nodes of each level are split on rayon's threads (same tree).
    fn build(points: &[Point3f], original: Option<&[u32]>, parallel: bool) -> ExactTree {
        let n = points.len();
        let leaves = n.div_ceil(EXACT_LEAF).max(1).next_power_of_two();
        let depth = leaves.trailing_zeros();
        // Coordinates travel with their indices, so that the partitioning below reads
        // contiguous memory, as order-preserving integer keys (cheaper comparisons).
        let mut items: Vec<BuildItem> = points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let key = [order_key(p.x), order_key(p.y), order_key(p.z)];
                (key, original.map_or(i as u32, |o| o[i]))
            })
            .collect();
        let mut splits = vec![
            Split {
                value: 0.0,
                axis: 0
            };
            leaves
        ];
        // Level by level: the nodes of one level partition disjoint ranges of `items`.
        let mut level_first = 1usize; // first node of the level, = its number of nodes
        let mut level_splits: Vec<Split> = Vec::new();
        while level_first < leaves {
            let per_node = leaves / level_first; // leaves under each node of this level
            let mut rest = &mut items[..];
            let mut start = 0usize;
            let mut ranges: Vec<(&mut [BuildItem], usize)> = Vec::with_capacity(level_first);
            for j in 0..level_first {
                let end = leaf_start((j + 1) * per_node, n, depth);
                let (range, tail) = rest.split_at_mut(end - start);
                let mid = leaf_start(j * per_node + per_node / 2, n, depth) - start;
                ranges.push((range, mid));
                rest = tail;
                start = end;
            }
            // Each task splits at least PARALLEL_SPLIT_ITEMS points (the nodes of a deep
            // level in groups): smaller tasks cost more to hand over than to do.
            let per_range = n / level_first;
            if parallel && level_first > 1 && n >= 2 * PARALLEL_SPLIT_ITEMS {
                ranges
                    .par_iter_mut()
                    .with_min_len(PARALLEL_SPLIT_ITEMS.div_ceil(per_range.max(1)))
                    .map(|(range, mid)| split_at_median(range, *mid))
                    .collect_into_vec(&mut level_splits);
            } else {
                level_splits.clear();
                level_splits.extend(
                    ranges
                        .iter_mut()
                        .map(|(range, mid)| split_at_median(range, *mid)),
                );
            }
            splits[level_first..2 * level_first].copy_from_slice(&level_splits);
            level_first *= 2;
        }
        ExactTree {
            splits,
            coords: items.iter().map(|it| it.0.map(from_order_key)).collect(),
            index: items.iter().map(|it| it.1).collect(),
            leaves,
            depth,
        }
    }

    /// The nearest point by (our `f32` squared distance, original index): `(index, dist2)`;
    /// `None` when every distance overflows. `query` is finite.
    fn nearest(&self, query: &Point3f) -> Option<(u32, f32)> {
        let mut best = NearestOne {
            dist2: f32::INFINITY,
            index: u32::MAX,
        };
        self.search(query, &mut best);
        best.dist2.is_finite().then_some((best.index, best.dist2))
    }

    /// [`Self::nearest`] among the points with `dist2 <= r2` (not NaN): the search starts with
    /// `r2` as its bound, so it prunes every cell beyond it from the start. `query` is finite.
    fn nearest_within(&self, query: &Point3f, r2: f32) -> Option<(u32, f32)> {
        // `index = u32::MAX` loses every tie, so a point at exactly `r2` is still taken.
        let mut best = NearestOne {
            dist2: r2,
            index: u32::MAX,
        };
        self.search(query, &mut best);
        (best.index != u32::MAX && best.dist2.is_finite()).then_some((best.index, best.dist2))
    }

    /// Whether some point has `dist2 <= r2` (not NaN). `query` is finite.
    fn any_within(&self, query: &Point3f, r2: f32) -> bool {
        let mut any = AnyWithin { r2, found: false };
        self.search(query, &mut any);
        any.found
    }

    /// The at most `k` (`1..=EXACT_KNN_MAX`) nearest points with `dist2 <= r2` (which may be
    /// infinite), sorted by (distance, index), into `out` (cleared first). `query` is finite.
    fn knn_within(&self, query: &Point3f, k: usize, r2: f32, out: &mut Vec<Neighbor>) {
        let mut best = NearestK {
            items: [(0.0, 0); EXACT_KNN_MAX],
            len: 0,
            k: k.clamp(1, EXACT_KNN_MAX),
            r2,
        };
        self.search(query, &mut best);
        out.clear();
        out.extend(
            best.items[..best.len]
                .iter()
                .map(|&(dist2, index)| Neighbor {
                    index: index as usize,
                    dist2,
                }),
        );
    }

    /// [`Self::knn_within`] for any `k >= 1`: candidates are buffered in `out`, and whenever
    /// `2k` have been collected the best `k` are selected, which bounds the search.
    fn knn_many_within(&self, query: &Point3f, k: usize, r2: f32, out: &mut Vec<Neighbor>) {
        out.clear();
        let k = k.max(1);
        let mut best = NearestMany { out, k, limit: r2 };
        self.search(query, &mut best);
        keep_best(best.out, k);
        sort_neighbors(out);
    }

    /// Every point with `dist2 <= r2` (finite), appended to `out` unsorted. `query` is finite.
    fn within(&self, query: &Point3f, r2: f32, out: &mut Vec<Neighbor>) {
        self.search(query, &mut Within { r2, out });
    }

    /// Depth-first search: a branch-free descent to the query's leaf that stacks each far
    /// child with the lower bound of its cell (per-axis squared offsets, Arya & Mount 1993,
    /// "Algorithms for fast vector quantization"), then the stacked cells deepest first while
    /// their bound is within [`inflate`]`(best.limit())`.
    #[inline(always)]
    fn search<C: LeafCollector>(&self, query: &Point3f, best: &mut C) {
        let q = [query.x, query.y, query.z];
        let n = self.coords.len();
        // Stacked cells have strictly increasing depths: at most `depth <= 32` of them.
        let mut stack = [(0u32, [0.0f32; 3]); 32];
        let mut top = 0usize;
        let mut node = 1usize;
        let mut off2 = [0.0f32; 3];
        loop {
            while node < self.leaves {
                let Split { value, axis } = self.splits[node];
                let axis = axis as usize;
                let diff = q[axis] - value;
                let near = 2 * node + usize::from(diff >= 0.0);
                let mut far_off2 = off2;
                far_off2[axis] = off2[axis].max(diff * diff);
                stack[top] = ((near ^ 1) as u32, far_off2);
                top += 1;
                node = near;
            }
            let leaf = node - self.leaves;
            let lo = leaf_start(leaf, n, self.depth);
            let hi = leaf_start(leaf + 1, n, self.depth);
            best.scan(&self.coords[lo..hi], &self.index[lo..hi], &q);
            // Only a bound clearly above the limit may prune: points tied with it (smaller
            // index wins) must still be seen; see `inflate`.
            loop {
                if top == 0 {
                    return;
                }
                top -= 1;
                let (cell, cell_off2) = stack[top];
                // Summed in the order of `dist2`, so that the bound never exceeds the
                // distance of a point in the cell (see `inflate`).
                if cell_bound(&cell_off2) <= inflate(best.limit()) {
                    node = cell as usize;
                    off2 = cell_off2;
                    break;
                }
            }
        }
    }
}

/// The state of an [`ExactTree`] search.
trait LeafCollector {
    /// Points with our distance above this can no longer enter the result.
    fn limit(&self) -> f32;
    /// Offers the points of one leaf.
    fn scan(&mut self, coords: &[[f32; 3]], index: &[u32], q: &[f32; 3]);
}

/// Whether some point has `dist2 <= r2`: once one is seen the limit drops below every bound,
/// which ends the search.
struct AnyWithin {
    r2: f32,
    found: bool,
}

impl LeafCollector for AnyWithin {
    #[inline(always)]
    fn limit(&self) -> f32 {
        if self.found { -1.0 } else { self.r2 }
    }

    #[inline(always)]
    fn scan(&mut self, coords: &[[f32; 3]], _index: &[u32], q: &[f32; 3]) {
        if !self.found {
            // An overflowing distance is never a neighbour (as in `nearest`).
            self.found = coords.iter().any(|p| {
                let d = dist2(p[0], p[1], p[2], q);
                d <= self.r2 && d < f32::INFINITY
            });
        }
    }
}

/// The best point so far by (distance, index); `dist2 == inf` while there is none.
struct NearestOne {
    dist2: f32,
    index: u32,
}

impl LeafCollector for NearestOne {
    #[inline(always)]
    fn limit(&self) -> f32 {
        self.dist2
    }

    #[inline(always)]
    fn scan(&mut self, coords: &[[f32; 3]], index: &[u32], q: &[f32; 3]) {
        for (p, &i) in coords.iter().zip(index) {
            let d = dist2(p[0], p[1], p[2], q);
            // `d == inf` (overflow) may tie with the initial state; `nearest` drops it.
            if d < self.dist2 || (d == self.dist2 && i < self.index) {
                self.dist2 = d;
                self.index = i;
            }
        }
    }
}

/// Every point with `dist2 <= r2` (finite).
struct Within<'a> {
    r2: f32,
    out: &'a mut Vec<Neighbor>,
}

impl LeafCollector for Within<'_> {
    #[inline(always)]
    fn limit(&self) -> f32 {
        self.r2
    }

    #[inline(always)]
    fn scan(&mut self, coords: &[[f32; 3]], index: &[u32], q: &[f32; 3]) {
        for (p, &i) in coords.iter().zip(index) {
            let d = dist2(p[0], p[1], p[2], q);
            if d <= self.r2 && d.is_finite() {
                self.out.push(Neighbor {
                    index: i as usize,
                    dist2: d,
                });
            }
        }
    }
}

/// Candidates for the best `k` with `dist2 <= limit`, unsorted; `limit` is `r2` until `2k`
/// candidates were seen, then the `k`-th best distance.
struct NearestMany<'a> {
    out: &'a mut Vec<Neighbor>,
    k: usize,
    limit: f32,
}

impl LeafCollector for NearestMany<'_> {
    #[inline(always)]
    fn limit(&self) -> f32 {
        self.limit
    }

    #[inline]
    fn scan(&mut self, coords: &[[f32; 3]], index: &[u32], q: &[f32; 3]) {
        for (p, &i) in coords.iter().zip(index) {
            let d = dist2(p[0], p[1], p[2], q);
            if d <= self.limit && d.is_finite() {
                self.out.push(Neighbor {
                    index: i as usize,
                    dist2: d,
                });
                if self.out.len() >= self.k.saturating_mul(2) {
                    keep_best(self.out, self.k);
                    self.limit = self.out[self.k - 1].dist2;
                }
            }
        }
    }
}

/// Keeps the `k >= 1` best of `v` by (distance, index), the `k`-th at `v[k - 1]`, unsorted.
fn keep_best(v: &mut Vec<Neighbor>, k: usize) {
    if v.len() > k {
        v.select_nth_unstable_by(k - 1, |a, b| {
            a.dist2.total_cmp(&b.dist2).then(a.index.cmp(&b.index))
        });
        v.truncate(k);
    }
}

/// The best `k` points so far with `dist2 <= r2`, sorted by (distance, index).
struct NearestK {
    items: [(f32, u32); EXACT_KNN_MAX],
    len: usize,
    k: usize,
    r2: f32,
}

impl LeafCollector for NearestK {
    #[inline(always)]
    fn limit(&self) -> f32 {
        if self.len == self.k {
            self.items[self.k - 1].0
        } else {
            self.r2
        }
    }

    #[inline]
    fn scan(&mut self, coords: &[[f32; 3]], index: &[u32], q: &[f32; 3]) {
        for (p, &i) in coords.iter().zip(index) {
            let d = dist2(p[0], p[1], p[2], q);
            if !(d <= self.limit() && d.is_finite()) {
                continue;
            }
            let mut j = if self.len < self.k {
                self.len += 1;
                self.len - 1
            } else {
                let (wd, wi) = self.items[self.k - 1];
                if d == wd && i > wi {
                    continue;
                }
                self.k - 1
            };
            // Insertion by (distance, index).
            while j > 0 {
                let (pd, pi) = self.items[j - 1];
                if d < pd || (d == pd && i < pi) {
                    self.items[j] = self.items[j - 1];
                    j -= 1;
                } else {
                    break;
                }
            }
            self.items[j] = (d, i);
        }
    }
}

/// First point of leaf `leaf` of `2^depth` over `n` points (`n` for `leaf == 2^depth`).
#[inline(always)]
fn leaf_start(leaf: usize, n: usize, depth: u32) -> usize {
    ((leaf as u64 * n as u64) >> depth) as usize
}

/// The lower bound of a cell from its per-axis squared offsets, in the order of [`dist2`].
#[inline(always)]
fn cell_bound(off2: &[f32; 3]) -> f32 {
    off2[0] + off2[1] + off2[2]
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

/// Partitions `range` at its `mid`-th point along the axis of largest extent: the split.
fn split_at_median(range: &mut [BuildItem], mid: usize) -> Split {
    let axis = widest_axis(range);
    let value = if mid < range.len() {
        // One key per axis: a constant index compiles to a plain load.
        match axis {
            0 => range.select_nth_unstable_by_key(mid, |it| it.0[0]),
            1 => range.select_nth_unstable_by_key(mid, |it| it.0[1]),
            _ => range.select_nth_unstable_by_key(mid, |it| it.0[2]),
        };
        from_order_key(range[mid].0[axis])
    } else {
        // An empty right half (fewer points than leaves): nothing to bound.
        f32::INFINITY
    };
    Split {
        value,
        axis: axis as u32,
    }
}

/// A point while [`ExactTree`] is built: order keys of its coordinates, original index.
type BuildItem = ([u32; 3], u32);

/// A key whose unsigned order is the order of the finite values `x` (`f32::total_cmp`).
#[inline]
fn order_key(x: f32) -> u32 {
    let bits = x.to_bits();
    if bits & 0x8000_0000 != 0 {
        !bits
    } else {
        bits | 0x8000_0000
    }
}

/// The inverse of [`order_key`].
#[inline]
fn from_order_key(key: u32) -> f32 {
    f32::from_bits(if key & 0x8000_0000 != 0 {
        key & 0x7fff_ffff
    } else {
        !key
    })
}

/// The axis along which the points of `items` spread the most (0 when empty).
fn widest_axis(items: &[BuildItem]) -> usize {
    let mut lo = [u32::MAX; 3];
    let mut hi = [u32::MIN; 3];
    for (key, _) in items {
        for a in 0..3 {
            lo[a] = lo[a].min(key[a]);
            hi[a] = hi[a].max(key[a]);
        }
    }
    let extent: [f32; 3] = std::array::from_fn(|a| from_order_key(hi[a]) - from_order_key(lo[a]));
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

    #[test]
    fn leaf_distance_is_bit_identical_to_nalgebra() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        // Magnitudes from subnormal to overflowing squares.
        let value = |rng: &mut rand_pcg::Pcg64| {
            let exp = rng.random_range(-140i32..70);
            (rng.random::<f32>() * 2.0 - 1.0) * 2f32.powi(exp)
        };
        for _ in 0..100_000 {
            let p = Point3f::new(value(&mut rng), value(&mut rng), value(&mut rng));
            let q = Point3f::new(value(&mut rng), value(&mut rng), value(&mut rng));
            let ours = dist2(p.x, p.y, p.z, &[q.x, q.y, q.z]);
            assert_eq!(
                ours.to_bits(),
                (p - q).norm_squared().to_bits(),
                "{p:?} {q:?}"
            );
        }
    }

    #[test]
    fn order_keys_sort_like_total_cmp_and_round_trip() {
        let values = [
            f32::MIN,
            -1.0e30,
            -1.5,
            -f32::MIN_POSITIVE,
            -1.0e-45,
            -0.0,
            0.0,
            1.0e-45,
            f32::MIN_POSITIVE,
            0.25,
            3.0e38,
            f32::MAX,
        ];
        for (i, &a) in values.iter().enumerate() {
            assert_eq!(from_order_key(order_key(a)).to_bits(), a.to_bits());
            for &b in &values[i + 1..] {
                assert!(order_key(a) < order_key(b), "{a} {b}");
            }
        }
    }

    #[test]
    fn cell_bound_never_exceeds_the_distance_of_a_point_beyond_the_splits() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        for _ in 0..200_000 {
            // One magnitude per case (rounding matters when the terms are comparable).
            let exp = rng.random_range(-140i32..62);
            let mut value = || (rng.random::<f32>() * 2.0 - 1.0) * 2f32.powi(exp);
            let p: [f32; 3] = std::array::from_fn(|_| value());
            let q: [f32; 3] = std::array::from_fn(|_| value());
            // Per axis: no split, or a split between q and p (inclusive; often p's own
            // coordinate, the case of equality), as in the tree.
            let mut off2 = [0.0f32; 3];
            for a in 0..3 {
                let split = match rng.random_range(0..3) {
                    0 => continue,
                    1 => p[a],
                    _ => {
                        let t = rng.random::<f32>();
                        let (lo, hi) = (q[a].min(p[a]), q[a].max(p[a]));
                        (q[a] + (p[a] - q[a]) * t).clamp(lo, hi)
                    }
                };
                let diff = q[a] - split;
                off2[a] = off2[a].max(diff * diff);
            }
            let d = dist2(p[0], p[1], p[2], &q);
            assert!(cell_bound(&off2) <= d, "{p:?} {q:?} {off2:?}");
        }
    }

    /// The parallel build (`new_built`) makes the very tree of the lazy serial one, with
    /// duplicates and non-finite points, on a cloud large enough for its parallel levels.
    #[test]
    fn built_tree_equals_the_lazy_tree() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        let mut pts: Vec<Point3f> = (0..70_000)
            .map(|_| {
                // A coarse lattice: many equal coordinates and equal points.
                let mut c = || (rng.random_range(0..400) as f32) * 1e-3;
                Point3f::new(c(), c(), c())
            })
            .collect();
        pts[17] = Point3f::new(f32::NAN, 0.0, 0.0);
        let lazy = KdTree::new(&pts).unwrap();
        let built = KdTree::new_built(&pts).unwrap();
        let (a, b) = (lazy.exact(), built.exact());
        assert_eq!(a.coords, b.coords);
        assert_eq!(a.index, b.index);
        assert_eq!((a.leaves, a.depth), (b.leaves, b.depth));
        assert!(a.leaves * EXACT_LEAF >= 4 * PARALLEL_SPLIT_ITEMS);
        for (x, y) in a.splits.iter().zip(&b.splits) {
            assert_eq!((x.value.to_bits(), x.axis), (y.value.to_bits(), y.axis));
        }
        let q = Point3f::new(0.2, 0.1, 0.3);
        assert_eq!(lazy.nearest(&q), built.nearest(&q));
    }
}
