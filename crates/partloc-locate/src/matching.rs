//! Descriptor correspondences from one distance matrix.
//!
//! The global search matches the model's descriptors against several targets (clusters off the
//! table, then everything off the table), each with mutual and plain nearest neighbours. All of
//! them are read from one model x scene matrix of squared descriptor distances, computed once in
//! parallel: a few hundred model points against a few thousand scene points is a few million
//! entries, cheaper than a tree search per target and direction in 33 dimensions. Ties go to the
//! lower index, so the result does not depend on the thread count.

use partloc_registration::Correspondence;
use rayon::prelude::*;

/// Squared Euclidean distances between every model and every scene descriptor.
#[derive(Debug, Clone)]
pub struct DescriptorDistances {
    rows: usize,
    cols: usize,
    d2: Vec<f32>,
}

/// Squared distance with eight independent accumulators (vectorizes to 256-bit lanes); the
/// summation order is fixed, so the value is the same on every machine and thread count.
fn dist2(a: &[f32; 33], b: &[f32; 33]) -> f32 {
    let mut acc = [0.0f32; 8];
    for k in 0..4 {
        for l in 0..8 {
            let d = a[8 * k + l] - b[8 * k + l];
            acc[l] += d * d;
        }
    }
    let d = a[32] - b[32];
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + d * d
}

impl DescriptorDistances {
    /// The matrix (row = model descriptor, column = scene descriptor) over the scene columns
    /// flagged in `needed` (others stay infinite). Non-finite descriptors get infinite distances
    /// and never match.
    pub fn new(model: &[[f32; 33]], scene: &[[f32; 33]], needed: &[bool]) -> Self {
        let cols = scene.len();
        let finite = |f: &[f32; 33]| f.iter().all(|v| v.is_finite());
        let scene_ok: Vec<bool> = scene
            .iter()
            .zip(needed)
            .map(|(f, &n)| n && finite(f))
            .collect();
        let d2: Vec<f32> = model
            .par_iter()
            .flat_map_iter(|m| {
                let ok = finite(m);
                scene.iter().zip(&scene_ok).map(move |(s, &sok)| {
                    if ok && sok {
                        dist2(m, s)
                    } else {
                        f32::INFINITY
                    }
                })
            })
            .collect();
        DescriptorDistances {
            rows: model.len(),
            cols,
            d2,
        }
    }

    /// Correspondences from every model descriptor to its nearest among the scene columns
    /// `subset` (`target` is the position in `subset`). With `mutual`, only pairs that are also
    /// the nearest model descriptor of their scene descriptor; when fewer than `min_mutual`
    /// survive, all nearest pairs are returned (Open3D's fallback).
    pub fn correspondences(
        &self,
        subset: &[usize],
        mutual: bool,
        min_mutual: usize,
    ) -> Vec<Correspondence> {
        if subset.is_empty() || self.rows == 0 {
            return Vec::new();
        }
        let forward: Vec<Option<usize>> = (0..self.rows)
            .into_par_iter()
            .with_min_len(64)
            .map(|i| {
                let row = &self.d2[i * self.cols..(i + 1) * self.cols];
                let mut best: Option<(usize, f32)> = None;
                for (pos, &j) in subset.iter().enumerate() {
                    let d = row[j];
                    if d.is_finite() && best.is_none_or(|(_, b)| d < b) {
                        best = Some((pos, d));
                    }
                }
                best.map(|(pos, _)| pos)
            })
            .collect();
        let plain: Vec<Correspondence> = forward
            .iter()
            .enumerate()
            .filter_map(|(i, f)| f.map(|target| Correspondence { source: i, target }))
            .collect();
        if !mutual {
            return plain;
        }
        let backward: Vec<Option<usize>> = subset
            .par_iter()
            .with_min_len(64)
            .map(|&j| {
                let mut best: Option<(usize, f32)> = None;
                for i in 0..self.rows {
                    let d = self.d2[i * self.cols + j];
                    if d.is_finite() && best.is_none_or(|(_, b)| d < b) {
                        best = Some((i, d));
                    }
                }
                best.map(|(i, _)| i)
            })
            .collect();
        let kept: Vec<Correspondence> = plain
            .iter()
            .filter(|c| backward[c.target] == Some(c.source))
            .copied()
            .collect();
        if kept.len() < min_mutual { plain } else { kept }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn desc(v: f32) -> [f32; 33] {
        let mut d = [0.0; 33];
        d[0] = v;
        d
    }

    #[test]
    fn matches_brute_force_and_mutual_filter() {
        let model = vec![desc(0.0), desc(1.0), desc(1.1)];
        let scene = vec![desc(1.05), desc(0.1), desc(5.0)];
        let m = DescriptorDistances::new(&model, &scene, &[true; 3]);
        let all = [0, 1, 2];
        let plain = m.correspondences(&all, false, 0);
        let pairs: Vec<(usize, usize)> = plain.iter().map(|c| (c.source, c.target)).collect();
        // 1.0 and 1.1 are both 0.05 from 1.05: the tie goes to... each row's own nearest.
        assert_eq!(pairs, vec![(0, 1), (1, 0), (2, 0)]);
        let mutual = m.correspondences(&all, true, 0);
        let pairs: Vec<(usize, usize)> = mutual.iter().map(|c| (c.source, c.target)).collect();
        // Scene 0 (1.05) is nearest to model 1 (tie with model 2, lower index wins).
        assert_eq!(pairs, vec![(0, 1), (1, 0)]);
        // A subset re-indexes the targets.
        let sub = m.correspondences(&[2, 1], false, 0);
        assert_eq!(sub[0].target, 1);
    }
}
