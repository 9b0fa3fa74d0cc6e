//! Correspondences from feature descriptors (e.g. 33-D FPFH, Rusu et al. 2009).
//!
//! For every source descriptor, the `top_k` nearest target descriptors in Euclidean distance
//! (exact, by a parallel brute-force scan: in 33 dimensions a kd-tree visits most leaves anyway,
//! see the crate's bench `feature_matching`). The optional mutual filter keeps a pair `(i, j)`
//! only when `i` is also among the `top_k` nearest source descriptors of `j` (with `top_k = 1`
//! this is Open3D's `mutual_filter`).
//!
//! Deterministic: neighbours are ordered by (distance, index), and the output is ordered by
//! source index, then rank.

use crate::error::RegistrationError;
use rayon::prelude::*;

/// Length of an FPFH descriptor.
pub const FPFH_DIM: usize = 33;

/// A source-target pair of point indices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Correspondence {
    /// Index into the source points.
    pub source: usize,
    /// Index into the target points.
    pub target: usize,
}

/// How to turn descriptors into correspondences.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FeatureMatchConfig {
    /// Candidates per source point (>= 1). Default 1 (Open3D). Larger values help when the
    /// descriptors are weak (repetitive geometry), at the price of a lower inlier ratio.
    pub top_k: usize,
    /// Keep only pairs that are also nearest from the target side. Default false.
    pub mutual_filter: bool,
}

impl Default for FeatureMatchConfig {
    fn default() -> Self {
        FeatureMatchConfig {
            top_k: 1,
            mutual_filter: false,
        }
    }
}

/// Queries per parallel task (fixed, so the work split never depends on the thread count;
/// each query is independent anyway).
const QUERY_CHUNK: usize = 64;
/// Queries compared against one data row before moving to the next.
const QUERY_BLOCK: usize = 8;

/// Squared Euclidean distance with 8 independent lanes (vectorises without reassociating; the
/// summation order is fixed, so the result is the same everywhere).
#[inline]
fn dist2<const D: usize>(a: &[f32; D], b: &[f32; D]) -> f32 {
    let mut acc = [0.0f32; 8];
    let full = D / 8;
    for c in 0..full {
        for l in 0..8 {
            let d = a[c * 8 + l] - b[c * 8 + l];
            acc[l] += d * d;
        }
    }
    let mut tail = 0.0f32;
    for i in full * 8..D {
        let d = a[i] - b[i];
        tail += d * d;
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

fn is_finite<const D: usize>(f: &[f32; D]) -> bool {
    f.iter().all(|v| v.is_finite())
}

/// The `k` nearest `data` descriptors of each query, as `(index, squared distance)` sorted by
/// (distance, index); fewer than `k` when `data` has fewer finite descriptors. Non-finite
/// descriptors never match and non-finite queries get no neighbour.
///
/// Uses a kd-tree (kiddo) for more than [`KD_TREE_MIN_DATA`] descriptors and a brute-force scan
/// below; both give the same, exact result. Measured on 5000 x 10000 33-D descriptors
/// (`benches/registration.rs`): for clustered descriptors (as FPFH are: the local geometry of a
/// part takes few distinct shapes) the tree is ~8x faster than the scan; for uniformly random
/// ones (the worst case for a tree) about equal.
pub fn nearest_descriptors<const D: usize>(
    queries: &[[f32; D]],
    data: &[[f32; D]],
    k: usize,
) -> Vec<Vec<(usize, f32)>> {
    if data.len() > KD_TREE_MIN_DATA
        && let Some(r) = nearest_descriptors_kd_tree(queries, data, k)
    {
        return r;
    }
    nearest_descriptors_brute_force(queries, data, k)
}

/// Below this many data descriptors, the scan beats building a tree.
pub const KD_TREE_MIN_DATA: usize = 256;

/// Relative slack between kiddo's squared distance and `dist2` (different summation order:
/// a few ulps apart), used to fetch every candidate that could tie with the k-th neighbour.
const DIST_SLACK: f32 = 1e-4;

/// [`nearest_descriptors`] through kiddo's immutable kd-tree. kiddo orders by its own distance
/// and leaves ties in tree order, so for each query we ask kiddo for k + 1 neighbours; when the
/// (k+1)-th is not within a slack of the k-th, the first k are recomputed with `dist2` and
/// ordered by (distance, index); otherwise everything within the k-th distance (plus slack) is
/// collected and ordered the same way. The result is exactly the brute-force one. `None` when
/// the tree cannot be built or `k = 0`.
pub fn nearest_descriptors_kd_tree<const D: usize>(
    queries: &[[f32; D]],
    data: &[[f32; D]],
    k: usize,
) -> Option<Vec<Vec<(usize, f32)>>> {
    let (ids, rows): (Vec<usize>, Vec<[f32; D]>) = data
        .iter()
        .enumerate()
        .filter(|(_, f)| is_finite(f))
        .map(|(j, f)| (j, *f))
        .unzip();
    if rows.is_empty() || rows.len() > u32::MAX as usize {
        return None;
    }
    let tree: kiddo::ImmutableKdTree<f32, D> =
        kiddo::ImmutableKdTree::new_from_slice(&rows).ok()?;
    // One more than asked: when the (k+1)-th is clearly farther than the k-th, the k nearest
    // are settled and no tie can be hidden behind them.
    let fetch = std::num::NonZeroUsize::new((k + 1).min(rows.len()))?;
    if k == 0 {
        return None;
    }
    let chunks: Vec<Vec<Vec<(usize, f32)>>> = queries
        .par_chunks(QUERY_CHUNK)
        .map(|chunk| {
            let mut candidates: Vec<(usize, f32)> = Vec::new();
            chunk
                .iter()
                .map(|q| {
                    if !is_finite(q) {
                        return Vec::new();
                    }
                    let mut nn = tree
                        .query(q)
                        .nearest_n::<kiddo::SquaredEuclidean<f32>>(fetch)
                        .execute();
                    nn.sort_unstable_by(|a, b| a.distance.total_cmp(&b.distance));
                    candidates.clear();
                    let settled = nn.len() <= k
                        || nn[k].distance
                            > nn[k - 1].distance * (1.0 + DIST_SLACK) + f32::MIN_POSITIVE;
                    if settled {
                        candidates.extend(nn.iter().take(k).map(|n| {
                            let r = n.item as usize;
                            (r, dist2(q, &rows[r]))
                        }));
                    } else {
                        // A (near-)tie at the k-th place: fetch everyone who could share it.
                        let bound = nn[k - 1].distance * (1.0 + DIST_SLACK) + f32::MIN_POSITIVE;
                        tree.query(q)
                            .within::<kiddo::SquaredEuclidean<f32>>(bound)
                            .unsorted()
                            .visit(|r| {
                                let r = r.item as usize;
                                candidates.push((r, dist2(q, &rows[r])));
                            });
                    }
                    candidates.sort_unstable_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
                    candidates.truncate(k);
                    candidates.iter().map(|&(r, d)| (ids[r], d)).collect()
                })
                .collect()
        })
        .collect();
    Some(chunks.into_iter().flatten().collect())
}

/// [`nearest_descriptors`] by an exhaustive scan.
pub fn nearest_descriptors_brute_force<const D: usize>(
    queries: &[[f32; D]],
    data: &[[f32; D]],
    k: usize,
) -> Vec<Vec<(usize, f32)>> {
    // Non-finite data rows are dropped up front; `ids` maps back to the data index.
    let (ids, rows): (Vec<usize>, Vec<[f32; D]>) = data
        .iter()
        .enumerate()
        .filter(|(_, f)| is_finite(f))
        .map(|(j, f)| (j, *f))
        .unzip();
    let chunks: Vec<Vec<Vec<(usize, f32)>>> = queries
        .par_chunks(QUERY_CHUNK)
        .map(|chunk| {
            let mut out: Vec<Vec<(usize, f32)>> = Vec::with_capacity(chunk.len());
            // Queries are scanned in blocks of QUERY_BLOCK against each data row, so a row is
            // loaded once per block instead of once per query (the scan is memory bound).
            for block in chunk.chunks(QUERY_BLOCK) {
                let mut best: Vec<Vec<(usize, f32)>> =
                    block.iter().map(|_| Vec::with_capacity(k + 1)).collect();
                let active: Vec<bool> = block.iter().map(|q| k > 0 && is_finite(q)).collect();
                for (r, row) in rows.iter().enumerate() {
                    for (b, q) in block.iter().enumerate() {
                        if !active[b] {
                            continue;
                        }
                        let d2 = dist2(q, row);
                        let list = &mut best[b];
                        // Rows come in index order: a tie never displaces an earlier index.
                        if list.len() == k && d2 >= list[k - 1].1 {
                            continue;
                        }
                        let pos = list.partition_point(|e| e.1 <= d2);
                        list.insert(pos, (r, d2));
                        list.truncate(k);
                    }
                }
                for mut list in best {
                    for e in &mut list {
                        e.0 = ids[e.0];
                    }
                    out.push(list);
                }
            }
            out
        })
        .collect();
    chunks.into_iter().flatten().collect()
}

/// Feature-space correspondences from source to target descriptors (see the module doc).
pub fn match_features<const D: usize>(
    source_features: &[[f32; D]],
    target_features: &[[f32; D]],
    config: &FeatureMatchConfig,
) -> Result<Vec<Correspondence>, RegistrationError> {
    if config.top_k == 0 {
        return Err(RegistrationError::InvalidConfig {
            field: "top_k",
            value: "0".into(),
            reason: "must be >= 1",
        });
    }
    if source_features.is_empty() {
        return Err(RegistrationError::Empty("source_features"));
    }
    if target_features.is_empty() {
        return Err(RegistrationError::Empty("target_features"));
    }
    let forward = nearest_descriptors(source_features, target_features, config.top_k);
    let backward = config
        .mutual_filter
        .then(|| nearest_descriptors(target_features, source_features, config.top_k));
    let mut out = Vec::with_capacity(source_features.len() * config.top_k);
    for (i, candidates) in forward.iter().enumerate() {
        for &(j, _) in candidates {
            let keep = backward
                .as_ref()
                .is_none_or(|b| b[j].iter().any(|&(s, _)| s == i));
            if keep {
                out.push(Correspondence {
                    source: i,
                    target: j,
                });
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn random(seed: u64, n: usize) -> Vec<[f32; FPFH_DIM]> {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        (0..n)
            .map(|_| std::array::from_fn(|_| rng.random_range(0.0..1.0)))
            .collect()
    }

    #[test]
    fn brute_force_matches_naive_sort() {
        let q = random(1, 50);
        let d = random(2, 300);
        let got = nearest_descriptors_brute_force(&q, &d, 5);
        assert_eq!(got, nearest_descriptors_kd_tree(&q, &d, 5).unwrap());
        for (qi, row) in got.iter().enumerate() {
            let mut all: Vec<(usize, f32)> = d
                .iter()
                .enumerate()
                .map(|(j, x)| (j, q[qi].iter().zip(x).map(|(a, b)| (a - b) * (a - b)).sum()))
                .collect();
            all.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
            let want: Vec<usize> = all.iter().take(5).map(|x| x.0).collect();
            let idx: Vec<usize> = row.iter().map(|x| x.0).collect();
            assert_eq!(idx, want);
            for (a, b) in row.iter().zip(&all) {
                assert!((a.1 - b.1).abs() <= 1e-5 * b.1.max(1e-6));
            }
        }
    }

    #[test]
    fn kd_tree_equals_brute_force_with_duplicates_and_nan() {
        // Clustered descriptors with exact duplicates (ties) and invalid rows.
        let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
        let centres = random(10, 20);
        let mut make = |n: usize| -> Vec<[f32; FPFH_DIM]> {
            (0..n)
                .map(|_| {
                    let c = centres[rng.random_range(0..20)];
                    std::array::from_fn(|k| c[k] + rng.random_range(-0.02..0.02))
                })
                .collect()
        };
        let mut data = make(2000);
        for i in 0..100 {
            data[1000 + i] = data[i];
        }
        data[5][7] = f32::NAN;
        let mut queries = make(300);
        queries[3] = data[10]; // exactly on a duplicated row
        queries[4][0] = f32::INFINITY;
        for k in [1, 3] {
            let tree = nearest_descriptors_kd_tree(&queries, &data, k).unwrap();
            let brute = nearest_descriptors_brute_force(&queries, &data, k);
            assert_eq!(tree, brute, "k = {k}");
        }
        assert_eq!(
            nearest_descriptors_kd_tree(&queries, &data, 1).unwrap()[3],
            vec![(10, 0.0)]
        );
    }

    #[test]
    fn ties_go_to_the_lower_index_and_nan_never_matches() {
        let mut d = vec![[0.0f32; 4], [1.0; 4], [1.0; 4], [0.5; 4]];
        d[0][2] = f32::NAN;
        let got = nearest_descriptors(&[[1.0f32; 4]], &d, 3);
        assert_eq!(
            got[0].iter().map(|x| x.0).collect::<Vec<_>>(),
            vec![1, 2, 3]
        );
        assert!(nearest_descriptors(&[[f32::NAN; 4]], &d, 1)[0].is_empty());
    }

    #[test]
    fn mutual_filter_keeps_only_reciprocal_pairs() {
        // Target 0 is nearest to both sources; only source 0 is nearest to target 0.
        let src = [[0.0f32, 0.0], [0.4, 0.0]];
        let tgt = [[0.1f32, 0.0], [5.0, 0.0]];
        let all = match_features(&src, &tgt, &FeatureMatchConfig::default()).unwrap();
        assert_eq!(all.len(), 2);
        let mutual = match_features(
            &src,
            &tgt,
            &FeatureMatchConfig {
                mutual_filter: true,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(
            mutual,
            vec![Correspondence {
                source: 0,
                target: 0
            }]
        );
        let top2 = match_features(
            &src,
            &tgt,
            &FeatureMatchConfig {
                top_k: 2,
                mutual_filter: false,
            },
        )
        .unwrap();
        assert_eq!(top2.len(), 4);
        assert!(
            match_features(
                &src,
                &tgt,
                &FeatureMatchConfig {
                    top_k: 0,
                    mutual_filter: false
                }
            )
            .is_err()
        );
    }

    #[test]
    fn same_result_on_one_and_two_threads() {
        let q = random(3, 300);
        let d = random(4, 500);
        let cfg = FeatureMatchConfig {
            top_k: 2,
            mutual_filter: true,
        };
        let pool = |n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
        };
        let one = pool(1).install(|| match_features(&q, &d, &cfg).unwrap());
        let two = pool(2).install(|| match_features(&q, &d, &cfg).unwrap());
        assert_eq!(one, two);
        assert!(!one.is_empty());
    }
}
