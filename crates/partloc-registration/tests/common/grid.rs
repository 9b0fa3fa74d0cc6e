//! A uniform-grid nearest-neighbour index for tests and benches (exact, deterministic).
//!
//! Points are bucketed into cubic cells (counting sort, so each cell lists its points in index
//! order); a query visits cubic shells of cells around its own cell, nearest shell first, and
//! stops once the k-th best distance is below the distance to the next shell. Results equal
//! `BruteForce` exactly, including the tie-break by index.

use partloc_core::Point3f;
use partloc_core::knn::{NearestNeighbors, Neighbor, sort_neighbors};

#[derive(Debug, Clone)]
pub struct GridIndex {
    points: Vec<Point3f>,
    cell: f32,
    origin: [f32; 3],
    dims: [i64; 3],
    /// CSR layout: the points of cell `c` are `order[starts[c]..starts[c + 1]]`.
    starts: Vec<u32>,
    order: Vec<u32>,
}

impl GridIndex {
    pub fn new(points: &[Point3f], cell: f32) -> Self {
        let finite = |p: &Point3f| p.x.is_finite() && p.y.is_finite() && p.z.is_finite();
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for p in points.iter().filter(|p| finite(p)) {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if lo[0] > hi[0] {
            lo = [0.0; 3];
            hi = [0.0; 3];
        }
        let dims = [0, 1, 2].map(|k| ((hi[k] - lo[k]) / cell).floor() as i64 + 1);
        let mut grid = GridIndex {
            points: points.to_vec(),
            cell,
            origin: lo,
            dims,
            starts: Vec::new(),
            order: Vec::new(),
        };
        let ncells = (dims[0] * dims[1] * dims[2]) as usize;
        let mut counts = vec![0u32; ncells + 1];
        let cells: Vec<Option<usize>> = points
            .iter()
            .map(|p| finite(p).then(|| grid.linear(grid.cell_of(p))))
            .collect();
        for c in cells.iter().flatten() {
            counts[c + 1] += 1;
        }
        for c in 0..ncells {
            counts[c + 1] += counts[c];
        }
        let mut fill = counts.clone();
        let mut order = vec![0u32; counts[ncells] as usize];
        for (i, c) in cells.iter().enumerate() {
            if let Some(c) = c {
                order[fill[*c] as usize] = i as u32;
                fill[*c] += 1;
            }
        }
        grid.starts = counts;
        grid.order = order;
        grid
    }

    fn cell_of(&self, p: &Point3f) -> [i64; 3] {
        [0, 1, 2].map(|k| ((p[k] - self.origin[k]) / self.cell).floor() as i64)
    }

    fn linear(&self, c: [i64; 3]) -> usize {
        let c = [0, 1, 2].map(|k| c[k].clamp(0, self.dims[k] - 1));
        ((c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]) as usize
    }

    /// Calls `visit` for every point of every grid cell at Chebyshev distance exactly `r` from
    /// `qc`. Returns false when the shell lies entirely outside the grid on every side (so all
    /// larger shells do too).
    fn visit_shell(&self, qc: [i64; 3], r: i64, visit: &mut impl FnMut(usize)) -> bool {
        let lo = [0, 1, 2].map(|k| (qc[k] - r).max(0));
        let hi = [0, 1, 2].map(|k| (qc[k] + r).min(self.dims[k] - 1));
        let covers_all = (0..3).all(|k| qc[k] - r <= 0 && qc[k] + r >= self.dims[k] - 1);
        if (0..3).any(|k| lo[k] > hi[k]) {
            return !covers_all;
        }
        for z in lo[2]..=hi[2] {
            for y in lo[1]..=hi[1] {
                let on_boundary = (z - qc[2]).abs() == r || (y - qc[1]).abs() == r;
                let xs: &[i64] = &if on_boundary {
                    (lo[0]..=hi[0]).collect::<Vec<_>>()
                } else {
                    [qc[0] - r, qc[0] + r]
                        .into_iter()
                        .filter(|x| *x >= lo[0] && *x <= hi[0] && (r > 0 || *x == qc[0]))
                        .collect::<Vec<_>>()
                };
                let mut last = None;
                for &x in xs {
                    if last == Some(x) {
                        continue;
                    }
                    last = Some(x);
                    let c = ((z * self.dims[1] + y) * self.dims[0] + x) as usize;
                    for &i in &self.order[self.starts[c] as usize..self.starts[c + 1] as usize] {
                        visit(i as usize);
                    }
                }
            }
        }
        !covers_all
    }

    fn knn_impl(&self, query: &Point3f, k: usize, out: &mut Vec<Neighbor>) {
        out.clear();
        if k == 0 || self.order.is_empty() {
            return;
        }
        let qc = self.cell_of(query);
        let mut r = 0;
        loop {
            let more = self.visit_shell(qc, r, &mut |i| {
                let dist2 = (self.points[i] - query).norm_squared();
                if !dist2.is_finite() {
                    return;
                }
                let nb = Neighbor { index: i, dist2 };
                let worse = |a: &Neighbor, b: &Neighbor| {
                    a.dist2
                        .total_cmp(&b.dist2)
                        .then(a.index.cmp(&b.index))
                        .is_gt()
                };
                if out.len() == k {
                    if worse(&nb, &out[k - 1]) {
                        return;
                    }
                    out.pop();
                }
                let pos = out.partition_point(|o| !worse(o, &nb));
                out.insert(pos, nb);
            });
            // Every unvisited point is at least r * cell away from the query.
            // (1e-4 slack for cells assigned across a boundary by f32 rounding.)
            let bound = (r as f32 - 1e-4).max(0.0) * self.cell;
            if !more || (out.len() == k && out[k - 1].dist2 < bound * bound) {
                break;
            }
            r += 1;
        }
    }
}

impl NearestNeighbors for GridIndex {
    fn len(&self) -> usize {
        self.points.len()
    }

    fn nearest(&self, query: &Point3f) -> Option<Neighbor> {
        let mut out = Vec::with_capacity(1);
        self.knn_impl(query, 1, &mut out);
        out.first().copied()
    }

    fn knn(&self, query: &Point3f, k: usize, out: &mut Vec<Neighbor>) {
        self.knn_impl(query, k, out);
    }

    fn within_radius(&self, query: &Point3f, radius: f32, out: &mut Vec<Neighbor>) {
        out.clear();
        let r2 = radius * radius;
        let qc = self.cell_of(query);
        let reach = (radius / self.cell).ceil() as i64 + 1;
        for r in 0..=reach {
            self.visit_shell(qc, r, &mut |i| {
                let dist2 = (self.points[i] - query).norm_squared();
                if dist2 <= r2 {
                    out.push(Neighbor { index: i, dist2 });
                }
            });
        }
        sort_neighbors(out);
    }
}
