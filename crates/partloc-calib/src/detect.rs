//! Checkerboard detection: X-junction candidates, grid growing, corner order, subpixel refinement.
//!
//! 1. **Candidates.** The image is smoothed with a Gaussian (sigma [`DetectOptions::response_sigmas`])
//!    and the saddle response `S = Ixy^2 - Ixx Iyy = -det(H)` of the Hessian is computed. At an
//!    ideal X-junction of contrast `C` seen at scale `sigma`, `Ixy = C / (pi sigma^2)` and
//!    `Ixx = Iyy = 0`, so `sqrt(S) pi sigma^2` estimates the junction's contrast in grey levels;
//!    edges (rank-1 Hessian) and blobs (`det H > 0`) give no response. Local maxima above
//!    [`DetectOptions::min_contrast`] are candidates. Each candidate gets its two edge directions
//!    (the two modes of a gradient-orientation histogram around it) and its polarity (the
//!    direction of the bright diagonal: the eigenvector of the larger Hessian eigenvalue). Along
//!    an edge the polarity of neighbouring junctions turns by about 90 degrees; along a diagonal
//!    it stays.
//! 2. **Grid.** From the strongest candidates as seeds, a 3x3 patch is built from the nearest
//!    candidates along the seed's edge directions (opposite polarity, an edge of the neighbour
//!    pointing back) and the diagonal predictions, then grown one full row or column at a time
//!    with perspective-aware extrapolation. A grid whose size is the requested `cols x rows` (in
//!    either orientation) is the board; grids of other sizes are reported in the rejection, so a
//!    7x9 board beside the requested 8x9 one is ignored.
//! 3. **Order.** See [`BoardSpec`]: corner `r * cols + c`, board x along the rows of `cols`
//!    corners. Of the four numberings with that shape, the two mirrored ones are discarded (the
//!    board frame must be right-handed with z into the board, i.e. the image-space cross product
//!    of the x and y steps is positive), and of the remaining two the one whose square between
//!    corners `0, 1, cols, cols + 1` is dark is chosen. This fixes the origin from the printed
//!    pattern whenever `cols + rows` is odd (e.g. 8x9, 6x9), so poses do not flip between views.
//!    For boards with `cols + rows` even the pattern is symmetric under a half turn and corner 0
//!    is the candidate closest to the image's top-left corner.
//! 4. **Subpixel.** Every corner is refined by the gradient-orthogonality condition of Förstner &
//!    Gülch (1987) (the principle of OpenCV's `cornerSubPix`): in a neighbourhood of the corner
//!    `q`, the image gradient `g_p` at each pixel `p` on an edge is orthogonal to `q - p`, so `q`
//!    minimizes `sum w_p (g_p . (q - p))^2`. The weights are a Gaussian of the distance to the
//!    current estimate with a radius derived from the local square size (a fraction of the
//!    distance to the nearest grid neighbour), never a fixed window, so the window cannot reach
//!    a neighbouring corner's edges on small squares and the iteration cannot jump to it.

use crate::board::BoardSpec;
use nalgebra::{Matrix2, Point2, Vector2};
use partloc_core::image::GrayImage;
use serde::Serialize;

/// Detector settings.
#[derive(Debug, Clone)]
pub struct DetectOptions {
    /// Gaussian scales of the saddle response in pixels, tried in order until the board is
    /// found (the larger ones bridge motion blur and over-exposure, where the dark squares no
    /// longer touch at their corners).
    pub response_sigmas: Vec<f32>,
    /// Minimum junction contrast (grey levels) of a candidate.
    pub min_contrast: f32,
    /// At most this many candidates (the strongest) are kept.
    pub max_candidates: usize,
    /// At most this many seeds are tried.
    pub max_seeds: usize,
    /// Subpixel refinement window radius as a fraction of the local corner spacing.
    pub window_fraction: f64,
    /// Refine corners to subpixel accuracy.
    pub refine: bool,
    /// Accept boards with occluded corners: the grid may have holes, but its extent must be the
    /// whole `cols x rows` board (so that every found corner is identified) and at least half
    /// of the corners must be seen. Off by default, so that every returned corner is measured.
    pub allow_partial: bool,
}

impl Default for DetectOptions {
    fn default() -> Self {
        DetectOptions {
            response_sigmas: vec![1.5, 3.0, 1.0, 2.2, 4.5],
            min_contrast: 10.0,
            max_candidates: 3000,
            max_seeds: 80,
            window_fraction: 0.7,
            refine: true,
            allow_partial: false,
        }
    }
}

/// A detected board.
#[derive(Debug, Clone, Serialize)]
pub struct BoardDetection {
    /// Inner corners per row.
    pub cols: usize,
    /// Rows of inner corners.
    pub rows: usize,
    /// Corner pixels in board order (`r * cols + c`), pixel centres at integers.
    pub corners: Vec<Point2<f64>>,
    /// Whether each corner was measured. Always all true unless
    /// [`DetectOptions::allow_partial`] is set; then occluded corners are false and their
    /// `corners` entry is only a homography prediction (never use it as a measurement;
    /// [`crate::View::from_detection`] keeps the measured corners only).
    pub visible: Vec<bool>,
    /// Subpixel window radius used for each corner (pixels).
    pub window_radius: Vec<f64>,
    /// True when corner 0 was fixed by the colour of the squares (always for `cols + rows` odd).
    pub origin_from_colour: bool,
}

/// Why no board was returned for an image.
#[derive(Debug, Clone, PartialEq, thiserror::Error, Serialize)]
pub enum Rejection {
    /// The requested pattern is degenerate.
    #[error("board of {cols}x{rows} inner corners is invalid (need at least 2x2)")]
    InvalidBoard {
        /// Requested columns.
        cols: usize,
        /// Requested rows.
        rows: usize,
    },
    /// Image smaller than any board could be.
    #[error("image of {width}x{height} pixels is too small")]
    ImageTooSmall {
        /// Width.
        width: usize,
        /// Height.
        height: usize,
    },
    /// The pixel buffer does not match the size.
    #[error("image claims {width}x{height} pixels but holds {pixels}")]
    InvalidImage {
        /// Width.
        width: usize,
        /// Height.
        height: usize,
        /// Pixels in the buffer.
        pixels: usize,
    },
    /// Fewer X-junctions than corners.
    #[error("only {found} X-junction candidates in the image, the board needs {needed}")]
    TooFewJunctions {
        /// Candidates found.
        found: usize,
        /// Corners of the board.
        needed: usize,
    },
    /// No checkerboard grid at all.
    #[error("no checkerboard grid found")]
    NoGrid,
    /// Grids were found, none of the requested size.
    #[error("checkerboard grids found with {found:?} inner corners, none with {cols}x{rows}")]
    WrongSize {
        /// Requested columns.
        cols: usize,
        /// Requested rows.
        rows: usize,
        /// Sizes (cols, rows) of the largest grids found.
        found: Vec<(usize, usize)>,
    },
    /// Subpixel refinement moved a corner implausibly far.
    #[error("subpixel refinement of corner {index} failed (moved {moved_px:.2} px)")]
    RefinementFailed {
        /// Corner index.
        index: usize,
        /// How far it moved.
        moved_px: f64,
    },
}

/// An X-junction candidate.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    p: Vector2<f32>,
    strength: f32,
    /// Angle (mod pi) of the bright diagonal.
    bright: f32,
    /// Unit edge directions.
    edges: [Vector2<f32>; 2],
}

/// Float image with the derived maps the detector needs.
struct Maps {
    sigma: f32,
    w: usize,
    h: usize,
    /// Smoothed image.
    smooth: Vec<f32>,
}

/// Finds the `board.cols x board.rows` checkerboard in `image`.
pub fn detect_board(
    image: &GrayImage,
    board: &BoardSpec,
    opts: &DetectOptions,
) -> Result<BoardDetection, Rejection> {
    let (cols, rows) = (board.cols, board.rows);
    if cols < 2 || rows < 2 {
        return Err(Rejection::InvalidBoard { cols, rows });
    }
    let (w, h) = (image.width, image.height);
    if image.data.len() != w * h {
        return Err(Rejection::InvalidImage {
            width: w,
            height: h,
            pixels: image.data.len(),
        });
    }
    if w < 16 || h < 16 {
        return Err(Rejection::ImageTooSmall {
            width: w,
            height: h,
        });
    }
    let raw: Vec<f32> = image.data.iter().map(|&v| v as f32).collect();
    let mut first_err = None;
    for &sigma in &opts.response_sigmas {
        match detect_at_scale(&raw, w, h, sigma, board, opts) {
            Ok(d) => return Ok(d),
            Err(e) => {
                // Keep the most informative reason: a grid of the wrong size beats "no grid".
                let better = match (&first_err, &e) {
                    (None, _) => true,
                    (Some(Rejection::WrongSize { .. }), _) => false,
                    (Some(_), Rejection::WrongSize { .. }) => true,
                    _ => false,
                };
                if better {
                    first_err = Some(e);
                }
            }
        }
    }
    Err(first_err.unwrap_or(Rejection::NoGrid))
}

fn detect_at_scale(
    raw: &[f32],
    w: usize,
    h: usize,
    sigma: f32,
    board: &BoardSpec,
    opts: &DetectOptions,
) -> Result<BoardDetection, Rejection> {
    let (cols, rows) = (board.cols, board.rows);
    let smooth = gaussian_blur(raw, w, h, sigma);
    let maps = Maps {
        sigma,
        w,
        h,
        smooth,
    };
    let cands = candidates(&maps, opts);
    if cands.len() < 9 {
        return Err(Rejection::TooFewJunctions {
            found: cands.len(),
            needed: cols * rows,
        });
    }
    let mut used = vec![false; cands.len()];
    let mut found_sizes: Vec<(usize, usize)> = Vec::new();
    let max_dim = cols.max(rows) + 2;
    let mut seeds_tried = 0;
    for seed in 0..cands.len() {
        if used[seed] {
            continue;
        }
        if seeds_tried >= opts.max_seeds {
            break;
        }
        seeds_tried += 1;
        let Some(mut grid) = seed_grid(&cands, seed, &used) else {
            continue;
        };
        grow(&cands, &mut grid, max_dim);
        for row in &grid {
            for &i in row {
                used[i] = true;
            }
        }
        let ni = grid.len();
        let nj = grid[0].len();
        let full: Vec<Vec<Option<usize>>> = grid
            .iter()
            .map(|r| r.iter().map(|&i| Some(i)).collect())
            .collect();
        let partial = if (nj, ni) == (cols, rows) || (nj, ni) == (rows, cols) {
            full
        } else if opts.allow_partial {
            match grow_partial(&cands, &grid, cols.max(rows), &mut used) {
                Some(g) => g,
                None => {
                    found_sizes.push((nj, ni));
                    continue;
                }
            }
        } else {
            found_sizes.push((nj, ni));
            continue;
        };
        let (pi, pj) = (partial.len(), partial[0].len());
        let known_grid = if pj == cols && pi == rows {
            partial
        } else if pj == rows && pi == cols {
            transpose(&partial)
        } else {
            found_sizes.push((pj, pi));
            continue;
        };
        // Junctions next to a hole are partly covered by the occluder: their refined position
        // is biased, so they count as occluded too.
        let known_grid = erode_holes(&known_grid);
        let Some(pts) = fill_missing(&known_grid, &cands) else {
            found_sizes.push((nj, ni));
            continue;
        };
        let (ordered, from_colour) = order_grid(pts, board, &maps);
        let mut corners: Vec<Point2<f64>> = ordered.iter().map(|p| Point2::from(p.0)).collect();
        let visible: Vec<bool> = ordered.iter().map(|p| p.1).collect();
        let spacing = local_spacing(&corners, cols, rows);
        let window_radius: Vec<f64> = spacing
            .iter()
            .map(|s| (s * opts.window_fraction).clamp(2.0, 20.0))
            .collect();
        if opts.refine {
            refine_corners(raw, w, h, &mut corners, &visible, &window_radius, &spacing)?;
        }
        return Ok(BoardDetection {
            cols,
            rows,
            corners,
            visible,
            window_radius,
            origin_from_colour: from_colour,
        });
    }
    if found_sizes.is_empty() {
        if cands.len() < cols * rows {
            return Err(Rejection::TooFewJunctions {
                found: cands.len(),
                needed: cols * rows,
            });
        }
        return Err(Rejection::NoGrid);
    }
    found_sizes.sort_by_key(|&(a, b)| std::cmp::Reverse(a * b));
    found_sizes.dedup();
    found_sizes.truncate(3);
    Err(Rejection::WrongSize {
        cols,
        rows,
        found: found_sizes,
    })
}

/// Separable Gaussian blur (clamped borders), `f32`.
pub(crate) fn gaussian_blur(src: &[f32], w: usize, h: usize, sigma: f32) -> Vec<f32> {
    let r = (2.5 * sigma).ceil().max(1.0) as usize;
    let mut k: Vec<f32> = (0..=2 * r)
        .map(|i| {
            let d = i as f32 - r as f32;
            (-d * d / (2.0 * sigma * sigma)).exp()
        })
        .collect();
    let s: f32 = k.iter().sum();
    k.iter_mut().for_each(|v| *v /= s);
    let mut tmp = vec![0.0f32; w * h];
    let mut line = vec![0.0f32; w.max(h) + 2 * r];
    for y in 0..h {
        let row = &src[y * w..(y + 1) * w];
        for i in 0..w + 2 * r {
            line[i] = row[(i as i64 - r as i64).clamp(0, w as i64 - 1) as usize];
        }
        let out = &mut tmp[y * w..(y + 1) * w];
        for (t, kv) in k.iter().enumerate() {
            for (o, l) in out.iter_mut().zip(&line[t..t + w]) {
                *o += kv * l;
            }
        }
    }
    let mut out = vec![0.0f32; w * h];
    for y in 0..h {
        let dst = &mut out[y * w..(y + 1) * w];
        for (t, kv) in k.iter().enumerate() {
            let yy = (y as i64 + t as i64 - r as i64).clamp(0, h as i64 - 1) as usize;
            let src_row = &tmp[yy * w..(yy + 1) * w];
            for (d, s) in dst.iter_mut().zip(src_row) {
                *d += kv * s;
            }
        }
    }
    out
}

/// Saddle-response candidates, strongest first.
fn candidates(m: &Maps, opts: &DetectOptions) -> Vec<Candidate> {
    let (w, h) = (m.w, m.h);
    let s = &m.smooth;
    let hessian = |i: usize| {
        let ixx = s[i + 1] - 2.0 * s[i] + s[i - 1];
        let iyy = s[i + w] - 2.0 * s[i] + s[i - w];
        let ixy = 0.25 * (s[i + w + 1] - s[i + w - 1] - s[i - w + 1] + s[i - w - 1]);
        [ixx, ixy, iyy]
    };
    let mut resp = vec![0.0f32; w * h];
    let n = w - 2;
    for y in 1..h - 1 {
        // Equal-length shifted slices let the compiler drop bounds checks and vectorize.
        let up = &s[(y - 1) * w..y * w];
        let mid = &s[y * w..(y + 1) * w];
        let dn = &s[(y + 1) * w..(y + 2) * w];
        let (ul, ur) = (&up[0..n], &up[2..n + 2]);
        let (ml, mc, mr) = (&mid[0..n], &mid[1..n + 1], &mid[2..n + 2]);
        let (dl, dc, dr) = (&dn[0..n], &dn[1..n + 1], &dn[2..n + 2]);
        let uc = &up[1..n + 1];
        let out = &mut resp[y * w + 1..y * w + 1 + n];
        for k in 0..n {
            let ixx = mr[k] - 2.0 * mc[k] + ml[k];
            let iyy = dc[k] - 2.0 * mc[k] + uc[k];
            let ixy = 0.25 * (dr[k] - dl[k] - ur[k] + ul[k]);
            out[k] = (ixy * ixy - ixx * iyy).max(0.0);
        }
    }
    let scale = std::f32::consts::PI * m.sigma * m.sigma;
    let thr = (opts.min_contrast / scale).powi(2);
    let border = 3usize;
    let mut out: Vec<Candidate> = Vec::new();
    for y in border..h - border {
        for x in border..w - border {
            let i = y * w + x;
            let v = resp[i];
            if v <= thr {
                continue;
            }
            // 5x5 non-maximum suppression; ties go to the first pixel in raster order.
            if resp[i - 1] >= v || resp[i + 1] > v || resp[i - w] >= v || resp[i + w] > v {
                continue;
            }
            let mut is_max = true;
            'nms: for dy in -2i64..=2 {
                for dx in -2i64..=2 {
                    if dx == 0 && dy == 0 {
                        continue;
                    }
                    let j = ((y as i64 + dy) as usize) * w + (x as i64 + dx) as usize;
                    let u = resp[j];
                    if u > v || (u == v && j < i) {
                        is_max = false;
                        break 'nms;
                    }
                }
            }
            if !is_max {
                continue;
            }
            // Quadratic peak interpolation.
            let fit = |a: f32, b: f32, c: f32| {
                let d = a - 2.0 * b + c;
                if d < 0.0 {
                    (0.5 * (a - c) / d).clamp(-0.5, 0.5)
                } else {
                    0.0
                }
            };
            let ox = fit(resp[i - 1], v, resp[i + 1]);
            let oy = fit(resp[i - w], v, resp[i + w]);
            let [a, b, c] = hessian(i);
            let bright = 0.5 * (2.0 * b).atan2(a - c);
            let p = Vector2::new(x as f32 + ox, y as f32 + oy);
            if !point_symmetric(m, p) {
                continue;
            }
            let Some(edges) = edge_directions(m, x, y) else {
                continue;
            };
            out.push(Candidate {
                p,
                strength: v.sqrt() * scale,
                bright,
                edges,
            });
        }
    }
    out.sort_by(|a, b| b.strength.total_cmp(&a.strength));
    out.truncate(opts.max_candidates);
    out
}

/// Bilinear sample of the smoothed image (clamped).
fn sample(m: &Maps, x: f32, y: f32) -> f32 {
    let x = x.clamp(0.0, (m.w - 1) as f32 - 1e-3);
    let y = y.clamp(0.0, (m.h - 1) as f32 - 1e-3);
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (fx, fy) = (x - x0 as f32, y - y0 as f32);
    let i = y0 * m.w + x0;
    let s = &m.smooth;
    (s[i] * (1.0 - fx) + s[i + 1] * fx) * (1.0 - fy)
        + (s[i + m.w] * (1.0 - fx) + s[i + m.w + 1] * fx) * fy
}

/// X-junction test of Bennett & Lasenby's ChESS detector (2014): on a ring around an X-junction
/// opposite samples are equal (the pattern is point-symmetric) while samples a quarter turn
/// apart differ; at an L-corner (a square's corner against a uniform margin) opposite samples
/// differ as much as quarter-turn ones. Accept when the "difference" response is below half of
/// the "sum" response.
fn point_symmetric(m: &Maps, p: Vector2<f32>) -> bool {
    const N: usize = 16;
    let r = (2.7 * m.sigma).max(2.5);
    // cos and sin of k * 2 pi / 16.
    const C: [f32; N] = [
        1.0,
        0.9238795,
        0.70710677,
        0.38268343,
        0.0,
        -0.38268343,
        -0.70710677,
        -0.9238795,
        -1.0,
        -0.9238795,
        -0.70710677,
        -0.38268343,
        0.0,
        0.38268343,
        0.70710677,
        0.9238795,
    ];
    let mut ring = [0.0f32; N];
    for (k, v) in ring.iter_mut().enumerate() {
        *v = sample(m, p.x + r * C[k], p.y + r * C[(k + 12) % N]);
    }
    let mut sum = 0.0;
    for n in 0..N / 4 {
        sum += ((ring[n] + ring[n + 8]) - (ring[n + 4] + ring[n + 12])).abs();
    }
    let mut diff = 0.0;
    for n in 0..N / 2 {
        diff += (ring[n] - ring[n + 8]).abs();
    }
    // sum has 4 terms of about 2C, diff 8 terms of about C (L-corner: 4 of them).
    diff < 0.5 * sum
}

/// The two dominant gradient orientations around a pixel, as unit edge directions.
fn edge_directions(m: &Maps, x: usize, y: usize) -> Option<[Vector2<f32>; 2]> {
    const BINS: usize = 36;
    let rr = (2.7 * m.sigma).round().max(3.0) as i64;
    let (w, h) = (m.w as i64, m.h as i64);
    let s = &m.smooth;
    let mut hist = [0.0f32; BINS];
    for dy in -rr..=rr {
        for dx in -rr..=rr {
            if dx * dx + dy * dy > rr * rr {
                continue;
            }
            let (xx, yy) = (x as i64 + dx, y as i64 + dy);
            if xx < 1 || yy < 1 || xx >= w - 1 || yy >= h - 1 {
                continue;
            }
            let i = (yy * w + xx) as usize;
            let gx = 0.5 * (s[i + 1] - s[i - 1]);
            let gy = 0.5 * (s[i + m.w] - s[i - m.w]);
            let mag = (gx * gx + gy * gy).sqrt();
            if mag < 1e-3 {
                continue;
            }
            let mut a = gy.atan2(gx);
            if a < 0.0 {
                a += std::f32::consts::PI;
            }
            let f = a / std::f32::consts::PI * BINS as f32;
            let b0 = (f.floor() as usize) % BINS;
            let t = f - f.floor();
            hist[b0] += mag * (1.0 - t);
            hist[(b0 + 1) % BINS] += mag * t;
        }
    }
    let mut sm = [0.0f32; BINS];
    for b in 0..BINS {
        sm[b] = 0.25 * hist[(b + BINS - 1) % BINS] + 0.5 * hist[b] + 0.25 * hist[(b + 1) % BINS];
    }
    let b1 = (0..BINS).max_by(|&a, &b| sm[a].total_cmp(&sm[b]))?;
    let circ = |a: usize, b: usize| {
        let d = a.abs_diff(b);
        d.min(BINS - d)
    };
    let b2 = (0..BINS)
        .filter(|&b| circ(b, b1) >= 5)
        .max_by(|&a, &b| sm[a].total_cmp(&sm[b]))?;
    if sm[b2] < 0.2 * sm[b1] {
        return None;
    }
    let peak = |b: usize| {
        let (l, c, r) = (sm[(b + BINS - 1) % BINS], sm[b], sm[(b + 1) % BINS]);
        let d = l - 2.0 * c + r;
        let off = if d < 0.0 { 0.5 * (l - r) / d } else { 0.0 };
        // Bin b covers [b, b+1) of the linear splat: its centre is at b.
        let normal = (b as f32 + off) / BINS as f32 * std::f32::consts::PI;
        let e = normal + std::f32::consts::FRAC_PI_2;
        Vector2::new(e.cos(), e.sin())
    };
    Some([peak(b1), peak(b2)])
}

/// |cos| of the angle between two directions (sign-free).
fn alignment(a: &Vector2<f32>, b: &Vector2<f32>) -> f32 {
    (a.dot(b) / (a.norm() * b.norm()).max(1e-12)).abs()
}

/// True when two candidates have opposite polarity (their bright diagonals differ by more than
/// 45 degrees).
fn opposite(a: &Candidate, b: &Candidate) -> bool {
    let mut d = (a.bright - b.bright).abs() % std::f32::consts::PI;
    if d > std::f32::consts::FRAC_PI_2 {
        d = std::f32::consts::PI - d;
    }
    d > std::f32::consts::FRAC_PI_4
}

/// Has one of its edges along `v` within the tolerance.
fn edge_along(c: &Candidate, v: &Vector2<f32>, cos_tol: f32) -> bool {
    c.edges.iter().any(|e| alignment(e, v) > cos_tol)
}

const EDGE_COS: f32 = 0.94; // 20 degrees
const GROW_EDGE_COS: f32 = 0.866; // 30 degrees

/// Nearest valid edge neighbour of `from` along `dir`.
fn neighbour_along(
    cands: &[Candidate],
    from: usize,
    dir: Vector2<f32>,
    used: &[bool],
) -> Option<usize> {
    let c = &cands[from];
    let mut best: Option<(usize, f32)> = None;
    for (k, n) in cands.iter().enumerate() {
        if k == from || used[k] {
            continue;
        }
        let v = n.p - c.p;
        let d = v.norm();
        if !(2.5..=250.0).contains(&d) {
            continue;
        }
        if v.dot(&dir) / d < EDGE_COS {
            continue;
        }
        if best.is_some_and(|(_, bd)| d >= bd) {
            continue;
        }
        if !opposite(c, n) || !edge_along(n, &v, EDGE_COS) {
            continue;
        }
        best = Some((k, d));
    }
    best.map(|b| b.0)
}

/// Candidate nearest to `pred` within `radius`, passing `ok`.
fn nearest_to(
    cands: &[Candidate],
    pred: Vector2<f32>,
    radius: f32,
    ok: impl Fn(usize, &Candidate) -> bool,
) -> Option<usize> {
    let mut best: Option<(usize, f32)> = None;
    let r2 = radius * radius;
    for (k, n) in cands.iter().enumerate() {
        let d2 = (n.p - pred).norm_squared();
        if d2 > r2 || best.is_some_and(|(_, bd)| d2 >= bd) {
            continue;
        }
        if ok(k, n) {
            best = Some((k, d2));
        }
    }
    best.map(|b| b.0)
}

/// The 3x3 patch around a seed, rows along the seed's second edge direction.
fn seed_grid(cands: &[Candidate], seed: usize, used: &[bool]) -> Option<Vec<Vec<usize>>> {
    let c = &cands[seed];
    let [e1, e2] = c.edges;
    let r1 = neighbour_along(cands, seed, e1, used)?;
    let l1 = neighbour_along(cands, seed, -e1, used)?;
    let d2 = neighbour_along(cands, seed, e2, used)?;
    let u2 = neighbour_along(cands, seed, -e2, used)?;
    let len = |a: usize| (cands[a].p - c.p).norm();
    let ratio_ok = |a: f32, b: f32| (0.5..=2.0).contains(&(a / b));
    if !ratio_ok(len(r1), len(l1)) || !ratio_ok(len(d2), len(u2)) {
        return None;
    }
    let min_len = len(r1).min(len(l1)).min(len(d2)).min(len(u2));
    let diag = |a: usize, b: usize| {
        let pred = cands[a].p + cands[b].p - c.p;
        nearest_to(cands, pred, 0.35 * min_len, |k, n| {
            !used[k] && k != seed && !opposite(c, n)
        })
    };
    let ul = diag(l1, u2)?;
    let ur = diag(r1, u2)?;
    let dl = diag(l1, d2)?;
    let dr = diag(r1, d2)?;
    let grid = vec![vec![ul, u2, ur], vec![l1, seed, r1], vec![dl, d2, dr]];
    let mut all: Vec<usize> = grid.iter().flatten().copied().collect();
    all.sort_unstable();
    all.dedup();
    (all.len() == 9).then_some(grid)
}

/// Grows the grid by full rows and columns while every new corner is found.
fn grow(cands: &[Candidate], grid: &mut Vec<Vec<usize>>, max_dim: usize) {
    let mut in_grid = vec![false; cands.len()];
    for row in grid.iter() {
        for &i in row {
            in_grid[i] = true;
        }
    }
    // Sides: 0 = rows after the last, 1 = rows before the first, 2 = columns after, 3 = before.
    let mut open = [true; 4];
    while open.iter().any(|&o| o) {
        for side in 0..4 {
            if !open[side] {
                continue;
            }
            let (ni, nj) = (grid.len(), grid[0].len());
            if (side < 2 && ni >= max_dim) || (side >= 2 && nj >= max_dim) {
                open[side] = false;
                continue;
            }
            // Lines perpendicular to the side, ordered towards it.
            let lines: Vec<Vec<usize>> = match side {
                0 => (0..nj)
                    .map(|j| (0..ni).map(|i| grid[i][j]).collect())
                    .collect(),
                1 => (0..nj)
                    .map(|j| (0..ni).rev().map(|i| grid[i][j]).collect())
                    .collect(),
                2 => (0..ni).map(|i| grid[i].clone()).collect(),
                _ => (0..ni)
                    .map(|i| grid[i].iter().rev().copied().collect())
                    .collect(),
            };
            let mut new = Vec::with_capacity(lines.len());
            for line in &lines {
                let n = line.len();
                let p1 = cands[line[n - 1]].p;
                let p0 = cands[line[n - 2]].p;
                let step = p1 - p0;
                let mut ratio = 1.0;
                if n >= 3 {
                    let pm = cands[line[n - 3]].p;
                    ratio = (step.norm() / (p0 - pm).norm().max(1e-6)).clamp(0.7, 1.4);
                }
                let pred = p1 + step * ratio;
                let last = &cands[line[n - 1]];
                let found = nearest_to(cands, pred, 0.35 * step.norm() * ratio, |k, c| {
                    let v = c.p - last.p;
                    // The prediction already fixes the position; the edge test only has to
                    // reject junctions of other structures, so it is looser than for seeds
                    // (strong perspective bends the local edge estimate).
                    !in_grid[k]
                        && opposite(last, c)
                        && edge_along(c, &v, GROW_EDGE_COS)
                        && edge_along(last, &v, GROW_EDGE_COS)
                });
                match found {
                    Some(k) => new.push(k),
                    None => break,
                }
            }
            let mut dedup = new.clone();
            dedup.sort_unstable();
            dedup.dedup();
            if new.len() != lines.len() || dedup.len() != new.len() {
                open[side] = false;
                continue;
            }
            for &k in &new {
                in_grid[k] = true;
            }
            match side {
                0 => grid.push(new),
                1 => grid.insert(0, new),
                2 => grid.iter_mut().zip(&new).for_each(|(r, &k)| r.push(k)),
                _ => grid.iter_mut().zip(&new).for_each(|(r, &k)| r.insert(0, k)),
            }
        }
    }
}

/// Hole-tolerant growth for occluded boards: from every pair of neighbouring grid corners the
/// next one along their line is predicted and accepted under the same tests as in [`grow`],
/// until nothing changes. Returns the grid over its extent (`None` entries are holes) when the
/// extent is at most `max_dim` in both directions and at least half of it was found.
fn grow_partial(
    cands: &[Candidate],
    grid: &[Vec<usize>],
    max_dim: usize,
    used: &mut [bool],
) -> Option<Vec<Vec<Option<usize>>>> {
    use std::collections::BTreeMap;
    let mut map: BTreeMap<(i64, i64), usize> = BTreeMap::new();
    let mut in_grid = vec![false; cands.len()];
    for (i, row) in grid.iter().enumerate() {
        for (j, &k) in row.iter().enumerate() {
            map.insert((i as i64, j as i64), k);
            in_grid[k] = true;
        }
    }
    let extent = |map: &BTreeMap<(i64, i64), usize>| {
        let (mut i0, mut i1, mut j0, mut j1) = (i64::MAX, i64::MIN, i64::MAX, i64::MIN);
        for &(i, j) in map.keys() {
            i0 = i0.min(i);
            i1 = i1.max(i);
            j0 = j0.min(j);
            j1 = j1.max(j);
        }
        (i0, i1, j0, j1)
    };
    loop {
        let mut added = false;
        let keys: Vec<(i64, i64)> = map.keys().copied().collect();
        for &(i, j) in &keys {
            for (di, dj) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
                let target = (i + di, j + dj);
                if map.contains_key(&target) {
                    continue;
                }
                let Some(&k0) = map.get(&(i - di, j - dj)) else {
                    continue;
                };
                let k1 = map[&(i, j)];
                let (p0, p1) = (cands[k0].p, cands[k1].p);
                let step = p1 - p0;
                let mut ratio = 1.0;
                if let Some(&km) = map.get(&(i - 2 * di, j - 2 * dj)) {
                    ratio = (step.norm() / (p0 - cands[km].p).norm().max(1e-6)).clamp(0.7, 1.4);
                }
                let pred = p1 + step * ratio;
                let last = &cands[k1];
                let found = nearest_to(cands, pred, 0.35 * step.norm() * ratio, |k, c| {
                    let v = c.p - last.p;
                    !in_grid[k]
                        && opposite(last, c)
                        && edge_along(c, &v, GROW_EDGE_COS)
                        && edge_along(last, &v, GROW_EDGE_COS)
                });
                if let Some(k) = found {
                    map.insert(target, k);
                    in_grid[k] = true;
                    added = true;
                }
            }
        }
        let (i0, i1, j0, j1) = extent(&map);
        if (i1 - i0 + 1) as usize > max_dim || (j1 - j0 + 1) as usize > max_dim {
            return None;
        }
        if !added {
            break;
        }
    }
    for &k in map.values() {
        used[k] = true;
    }
    let (i0, i1, j0, j1) = extent(&map);
    let (ni, nj) = ((i1 - i0 + 1) as usize, (j1 - j0 + 1) as usize);
    if 2 * map.len() < ni * nj {
        return None;
    }
    let mut out = vec![vec![None; nj]; ni];
    for (&(i, j), &k) in &map {
        out[(i - i0) as usize][(j - j0) as usize] = Some(k);
    }
    Some(out)
}

/// Removes the corners that have a missing 4-neighbour (inside the grid).
fn erode_holes(g: &[Vec<Option<usize>>]) -> Vec<Vec<Option<usize>>> {
    let (ni, nj) = (g.len(), g[0].len());
    let mut out = g.to_vec();
    for i in 0..ni {
        for j in 0..nj {
            let hole_next = (i > 0 && g[i - 1][j].is_none())
                || (i + 1 < ni && g[i + 1][j].is_none())
                || (j > 0 && g[i][j - 1].is_none())
                || (j + 1 < nj && g[i][j + 1].is_none());
            if hole_next {
                out[i][j] = None;
            }
        }
    }
    out
}

/// Grid of measured corners with the holes predicted by a homography from the grid indices
/// (fitted on the measured corners). `None` when the fit fails.
fn fill_missing(g: &[Vec<Option<usize>>], cands: &[Candidate]) -> Option<Vec<Vec<GridPoint>>> {
    let has_holes = g.iter().flatten().any(|k| k.is_none());
    let h = if has_holes {
        let mut plane = Vec::new();
        let mut image = Vec::new();
        for (i, row) in g.iter().enumerate() {
            for (j, k) in row.iter().enumerate() {
                if let Some(k) = k {
                    plane.push(Point2::new(j as f64, i as f64));
                    image.push(Point2::from(cands[*k].p.cast::<f64>()));
                }
            }
        }
        Some(crate::zhang::homography(&plane, &image)?)
    } else {
        None
    };
    Some(
        g.iter()
            .enumerate()
            .map(|(i, row)| {
                row.iter()
                    .enumerate()
                    .map(|(j, k)| match (k, &h) {
                        (Some(k), _) => (cands[*k].p.cast::<f64>(), true),
                        (None, Some(h)) => {
                            let q = h * nalgebra::Vector3::new(j as f64, i as f64, 1.0);
                            (Vector2::new(q.x / q.z, q.y / q.z), false)
                        }
                        (None, None) => (Vector2::zeros(), false),
                    })
                    .collect()
            })
            .collect(),
    )
}

fn transpose<T: Copy>(g: &[Vec<T>]) -> Vec<Vec<T>> {
    let (ni, nj) = (g.len(), g[0].len());
    (0..nj)
        .map(|j| (0..ni).map(|i| g[i][j]).collect())
        .collect()
}

/// Mean of the smoothed image in a small disc.
fn mean_around(m: &Maps, p: Vector2<f64>, r: f64) -> f64 {
    let ri = r.ceil() as i64;
    let (cx, cy) = (p.x.round() as i64, p.y.round() as i64);
    let mut acc = 0.0;
    let mut n = 0.0;
    for dy in -ri..=ri {
        for dx in -ri..=ri {
            let (x, y) = (cx + dx, cy + dy);
            if x < 0 || y < 0 || x >= m.w as i64 || y >= m.h as i64 {
                continue;
            }
            if ((x as f64 - p.x).powi(2) + (y as f64 - p.y).powi(2)) > r * r {
                continue;
            }
            acc += m.smooth[y as usize * m.w + x as usize] as f64;
            n += 1.0;
        }
    }
    if n > 0.0 { acc / n } else { 0.0 }
}

/// Chooses the corner numbering (see the module doc) and flattens the grid.
fn order_grid(mut g: Vec<Vec<GridPoint>>, board: &BoardSpec, m: &Maps) -> (Vec<GridPoint>, bool) {
    let (cols, rows) = (board.cols, board.rows);
    // Only measured corners vote (occluded ones, in partial detections, are predictions).
    let handed = |g: &Vec<Vec<GridPoint>>| {
        let mut s = 0.0;
        for r in 0..rows - 1 {
            for c in 0..cols - 1 {
                if !(g[r][c].1 && g[r][c + 1].1 && g[r + 1][c].1) {
                    continue;
                }
                let dx = g[r][c + 1].0 - g[r][c].0;
                let dy = g[r + 1][c].0 - g[r][c].0;
                s += dx.x * dy.y - dx.y * dy.x;
            }
        }
        s
    };
    let flip_rows = |g: &mut Vec<Vec<GridPoint>>| g.reverse();
    let rot180 = |g: &mut Vec<Vec<GridPoint>>| {
        g.reverse();
        g.iter_mut().for_each(|r| r.reverse());
    };
    if handed(&g) < 0.0 {
        flip_rows(&mut g);
    }
    let cell = |g: &Vec<Vec<GridPoint>>, r: usize, c: usize| {
        let q = [g[r][c], g[r][c + 1], g[r + 1][c], g[r + 1][c + 1]];
        let known = q.iter().all(|p| p.1);
        let centre = (q[0].0 + q[1].0 + q[2].0 + q[3].0) * 0.25;
        let radius = 0.2 * ((q[0].0 - q[3].0).norm()).min((q[1].0 - q[2].0).norm());
        (known, centre, radius)
    };
    if board.origin_from_colour() {
        // Dark cell (0,0) versus its bright neighbours (0,1) and (1,0), averaged over the board
        // for robustness: compare the mean of the "even" and the "odd" colour classes.
        let (mut even, mut odd, mut ne, mut no) = (0.0, 0.0, 0.0, 0.0);
        for r in 0..rows - 1 {
            for c in 0..cols - 1 {
                let (known, centre, radius) = cell(&g, r, c);
                if !known {
                    continue;
                }
                let v = mean_around(m, centre, radius.max(1.0));
                if (r + c) % 2 == 0 {
                    even += v;
                    ne += 1.0;
                } else {
                    odd += v;
                    no += 1.0;
                }
            }
        }
        if even / f64::max(ne, 1.0) > odd / f64::max(no, 1.0) {
            rot180(&mut g);
        }
        (g.into_iter().flatten().collect(), true)
    } else {
        let mut best = g.clone();
        let score = |g: &Vec<Vec<GridPoint>>| g[0][0].0.x + g[0][0].0.y;
        let mut alt = g.clone();
        rot180(&mut alt);
        if score(&alt) < score(&best) {
            best = alt;
        }
        if cols == rows {
            for k in 0..2 {
                // Quarter turns keep the handedness: transpose then flip rows.
                let mut q = transpose(&g);
                flip_rows(&mut q);
                if k == 1 {
                    rot180(&mut q);
                }
                if score(&q) < score(&best) {
                    best = q;
                }
            }
        }
        (best.into_iter().flatten().collect(), false)
    }
}

/// A grid corner: its pixel and whether it was measured (false: predicted behind an occluder).
type GridPoint = (Vector2<f64>, bool);

/// Distance of every corner to its nearest grid neighbour.
fn local_spacing(c: &[Point2<f64>], cols: usize, rows: usize) -> Vec<f64> {
    let mut out = vec![f64::INFINITY; c.len()];
    for r in 0..rows {
        for k in 0..cols {
            let i = r * cols + k;
            let mut best = f64::INFINITY;
            if k + 1 < cols {
                best = best.min((c[i + 1] - c[i]).norm());
            }
            if k > 0 {
                best = best.min((c[i - 1] - c[i]).norm());
            }
            if r + 1 < rows {
                best = best.min((c[i + cols] - c[i]).norm());
            }
            if r > 0 {
                best = best.min((c[i - cols] - c[i]).norm());
            }
            out[i] = best;
        }
    }
    out
}

/// Refines every corner on a lightly smoothed crop around the board (the smoothing, sigma
/// [`GRADIENT_SIGMA`], suppresses pixel noise and demosaicing artefacts in the gradients without
/// biasing them: a symmetric blur keeps an edge's gradient normal to it).
fn refine_corners(
    raw: &[f32],
    w: usize,
    h: usize,
    corners: &mut [Point2<f64>],
    visible: &[bool],
    window_radius: &[f64],
    spacing: &[f64],
) -> Result<(), Rejection> {
    let pad = window_radius.iter().fold(0.0f64, |a, &b| a.max(b)) + 6.0;
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for c in corners
        .iter()
        .zip(visible)
        .filter(|(_, v)| **v)
        .map(|(c, _)| c)
    {
        x0 = x0.min(c.x);
        y0 = y0.min(c.y);
        x1 = x1.max(c.x);
        y1 = y1.max(c.y);
    }
    let cx0 = ((x0 - pad).floor().max(0.0)) as usize;
    let cy0 = ((y0 - pad).floor().max(0.0)) as usize;
    let cx1 = ((x1 + pad).ceil() as usize).min(w - 1);
    let cy1 = ((y1 + pad).ceil() as usize).min(h - 1);
    let (cw, ch) = (cx1 - cx0 + 1, cy1 - cy0 + 1);
    let mut crop = Vec::with_capacity(cw * ch);
    for y in cy0..=cy1 {
        crop.extend_from_slice(&raw[y * w + cx0..=y * w + cx1]);
    }
    let crop = gaussian_blur(&crop, cw, ch, GRADIENT_SIGMA);
    let grad = gradients(&crop, cw, ch);
    let offset = Vector2::new(cx0 as f64, cy0 as f64);
    for (k, c) in corners.iter_mut().enumerate() {
        if !visible[k] {
            continue;
        }
        let start = c.coords - offset;
        let mut q = refine_corner(&grad, cw, ch, start, window_radius[k], false);
        let limit = 0.35 * spacing[k];
        let first = (q - start).norm();
        if !first.is_finite() || first > limit {
            // Pulled away by a strong straight edge that does not pass through the corner (a
            // thin board margin against a dark mount): retry with the robust weights.
            q = refine_corner(&grad, cw, ch, start, window_radius[k], true);
        }
        let moved = (q - start).norm();
        if !moved.is_finite() || moved > limit {
            return Err(Rejection::RefinementFailed {
                index: k,
                moved_px: moved,
            });
        }
        *c = Point2::from(q + offset);
    }
    Ok(())
}

/// Smoothing of the image before the subpixel gradients are taken (pixels).
const GRADIENT_SIGMA: f32 = 0.7;

/// Central-difference gradients.
fn gradients(img: &[f32], w: usize, h: usize) -> Vec<[f32; 2]> {
    let mut g = vec![[0.0f32; 2]; w * h];
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let i = y * w + x;
            g[i] = [
                0.5 * (img[i + 1] - img[i - 1]),
                0.5 * (img[i + w] - img[i - w]),
            ];
        }
    }
    g
}

/// Scale (pixels^-2) of the robust weight on the distance between a pixel's edge line and
/// the corner estimate: `1 / (1 + d^2 / delta^2)` with `delta = 1 px`.
const INV_DELTA2: f64 = 1.0;

/// Förstner gradient-orthogonality corner refinement with a Gaussian window of radius `radius`.
fn refine_corner(
    grad: &[[f32; 2]],
    w: usize,
    h: usize,
    start: Vector2<f64>,
    radius: f64,
    robust: bool,
) -> Vector2<f64> {
    let sigma = radius / 2.0;
    let inv2s2 = 1.0 / (2.0 * sigma * sigma);
    let mut q = start;
    for _ in 0..30 {
        let x0 = ((q.x - radius).floor() as i64).max(1);
        let x1 = ((q.x + radius).ceil() as i64).min(w as i64 - 2);
        let y0 = ((q.y - radius).floor() as i64).max(1);
        let y1 = ((q.y + radius).ceil() as i64).min(h as i64 - 2);
        // The Gaussian weight is separable: one exponential per row and per column.
        let wx: Vec<f64> = (x0..=x1)
            .map(|x| (-(x as f64 - q.x).powi(2) * inv2s2).exp())
            .collect();
        let mut a = Matrix2::<f64>::zeros();
        let mut b = Vector2::<f64>::zeros();
        let r2 = radius * radius;
        for y in y0..=y1 {
            let dy = y as f64 - q.y;
            let wy = (-dy * dy * inv2s2).exp();
            let row = &grad[y as usize * w..(y as usize + 1) * w];
            let (mut sxx, mut sxy, mut syy, mut bx, mut by) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for (k, x) in (x0..=x1).enumerate() {
                let dx = x as f64 - q.x;
                if dx * dx + dy * dy > r2 {
                    continue;
                }
                let [gx, gy] = row[x as usize];
                let (gx, gy) = (gx as f64, gy as f64);
                // Cauchy weight on the distance from q to this pixel's edge line: edges that do
                // not pass through the corner (a board border, a neighbour's far edge) lose
                // their pull (iteratively reweighted least squares).
                let g2 = gx * gx + gy * gy;
                let proj = gx * dx + gy * dy;
                let dist2 = proj * proj / g2.max(1e-12);
                let wgt = if robust {
                    wx[k] / (1.0 + dist2 * INV_DELTA2)
                } else {
                    wx[k]
                };
                let (gxx, gxy, gyy) = (wgt * gx * gx, wgt * gx * gy, wgt * gy * gy);
                sxx += gxx;
                sxy += gxy;
                syy += gyy;
                bx += gxx * x as f64 + gxy * y as f64;
                by += gxy * x as f64 + gyy * y as f64;
            }
            a[(0, 0)] += wy * sxx;
            a[(0, 1)] += wy * sxy;
            a[(1, 0)] += wy * sxy;
            a[(1, 1)] += wy * syy;
            b.x += wy * bx;
            b.y += wy * by;
        }
        let Some(inv) = a.try_inverse() else {
            return q;
        };
        let next = inv * b;
        let step = (next - q).norm();
        q = next;
        if !step.is_finite() || step < 1e-3 {
            break;
        }
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::{RenderOptions, board_pose, render_board};
    use partloc_core::camera::{CameraModel, DistortionModel};

    fn camera() -> CameraModel {
        CameraModel {
            width: 640,
            height: 480,
            fx: 620.0,
            fy: 622.0,
            cx: 318.0,
            cy: 243.0,
            model: DistortionModel::PlumbBob,
            distortion: vec![0.12, -0.3, 0.002, -0.003, 0.1],
        }
    }

    fn errors(d: &BoardDetection, truth: &[Point2<f64>]) -> Vec<f64> {
        let mut e: Vec<f64> = d
            .corners
            .iter()
            .zip(truth)
            .map(|(a, b)| (a - b).norm())
            .collect();
        e.sort_by(f64::total_cmp);
        e
    }

    #[test]
    fn finds_board_in_clutter_with_subpixel_accuracy_and_fixed_origin() {
        let board = BoardSpec::new(8, 9, 0.025);
        // Spins of 0 and 180 degrees: the same physical corner must come out first.
        for (k, spin) in [0.2f64, 0.2 + std::f64::consts::PI].into_iter().enumerate() {
            let pose = board_pose(&board, 0.6, Vector2::new(0.01, -0.01), 0.4, -0.3, spin);
            let view = render_board(
                &camera(),
                &board,
                &pose,
                &RenderOptions {
                    seed: k as u64,
                    ..Default::default()
                },
            );
            assert!(view.all_visible);
            let d = detect_board(&view.image, &board, &DetectOptions::default()).unwrap();
            assert!(d.origin_from_colour);
            let e = errors(&d, &view.corners);
            // Noise 2 grey levels at contrast 190, blur 0.7 px: a few hundredths of a pixel.
            assert!(e[e.len() / 2] < 0.05, "median {}", e[e.len() / 2]);
            assert!(e[e.len() - 1] < 0.3, "max {}", e[e.len() - 1]);
        }
    }

    #[test]
    fn ignores_board_of_other_size() {
        let other = BoardSpec::new(7, 9, 0.02);
        let pose = board_pose(&other, 0.5, Vector2::zeros(), 0.2, 0.1, 0.1);
        let view = render_board(&camera(), &other, &pose, &RenderOptions::default());
        let wanted = BoardSpec::new(8, 9, 0.02);
        match detect_board(&view.image, &wanted, &DetectOptions::default()) {
            Err(Rejection::WrongSize { found, .. }) => {
                assert!(
                    found.contains(&(7, 9)) || found.contains(&(9, 7)),
                    "{found:?}"
                );
            }
            other => panic!("expected WrongSize, got {other:?}"),
        }
        // The same image does hold the 7x9 board.
        let d = detect_board(&view.image, &other, &DetectOptions::default()).unwrap();
        assert_eq!(d.corners.len(), 63);
    }

    #[test]
    fn picks_the_requested_board_beside_a_board_of_another_size() {
        // The real frames hold a 7x9 paper board (20 mm) beside the 8x9 one (10 mm): compose
        // one image from two renders, the 8x9 board left, the 7x9 board right.
        let cam = camera();
        let b89 = BoardSpec::new(8, 9, 0.012);
        let b79 = BoardSpec::new(7, 9, 0.015);
        let p89 = board_pose(&b89, 0.5, Vector2::new(-0.075, 0.0), 0.3, 0.2, 0.15);
        let p79 = board_pose(&b79, 0.55, Vector2::new(0.09, 0.01), -0.2, 0.3, -0.1);
        let opts = RenderOptions {
            clutter: 0,
            ..Default::default()
        };
        let v89 = render_board(&cam, &b89, &p89, &opts);
        let v79 = render_board(
            &cam,
            &b79,
            &p79,
            &RenderOptions {
                seed: 5,
                ..opts.clone()
            },
        );
        assert!(v89.corners.iter().all(|p| p.x < 300.0) && v79.corners.iter().all(|p| p.x > 340.0));
        let mut img = v89.image.clone();
        for y in 0..img.height {
            for x in 320..img.width {
                img.set(x, y, v79.image.get(x, y));
            }
        }
        let d = detect_board(&img, &b89, &DetectOptions::default()).unwrap();
        let e = errors(&d, &v89.corners);
        assert!(e[e.len() - 1] < 0.3, "8x9: max error {}", e[e.len() - 1]);
        let d = detect_board(&img, &b79, &DetectOptions::default()).unwrap();
        assert_eq!(d.corners.len(), 63);
        assert!(!d.origin_from_colour);
        // A 6x9 board is in neither place: both grids are reported.
        match detect_board(&img, &BoardSpec::new(6, 9, 0.01), &DetectOptions::default()) {
            Err(Rejection::WrongSize { found, .. }) => assert!(found.len() >= 2, "{found:?}"),
            other => panic!("expected WrongSize, got {other:?}"),
        }
    }

    #[test]
    fn occluded_board_only_with_allow_partial() {
        let board = BoardSpec::new(8, 9, 0.025);
        let pose = board_pose(&board, 0.6, Vector2::zeros(), 0.3, -0.2, 0.1);
        let view = render_board(&camera(), &board, &pose, &RenderOptions::default());
        let mut img = view.image.clone();
        // A grey occluder over two inner corners of the middle row.
        let (a, b) = (view.corners[35], view.corners[37]);
        let (x0, x1) = (a.x.min(b.x) - 4.0, a.x.max(b.x) + 4.0);
        let (y0, y1) = (a.y.min(b.y) - 4.0, a.y.max(b.y) + 4.0);
        for y in y0 as usize..=y1 as usize {
            for x in x0 as usize..=x1 as usize {
                img.set(x, y, 140);
            }
        }
        assert!(detect_board(&img, &board, &DetectOptions::default()).is_err());
        let opts = DetectOptions {
            allow_partial: true,
            ..Default::default()
        };
        let d = detect_board(&img, &board, &opts).unwrap();
        let seen = d.visible.iter().filter(|&&v| v).count();
        assert!(!d.visible[36] && (50..72).contains(&seen), "{seen} visible");
        for k in 0..72 {
            if d.visible[k] {
                let e = (d.corners[k] - view.corners[k]).norm();
                assert!(e < 0.3, "corner {k}: {e}");
            }
        }
        // An unoccluded board comes out complete in partial mode too.
        let d = detect_board(&view.image, &board, &opts).unwrap();
        assert!(d.visible.iter().all(|&v| v));
    }

    #[test]
    fn blank_and_tiny_images_are_rejected_with_reasons() {
        let board = BoardSpec::new(8, 9, 0.02);
        let blank = GrayImage {
            width: 64,
            height: 48,
            data: vec![128; 64 * 48],
        };
        assert!(matches!(
            detect_board(&blank, &board, &DetectOptions::default()),
            Err(Rejection::TooFewJunctions { .. })
        ));
        let tiny = GrayImage {
            width: 4,
            height: 4,
            data: vec![0; 16],
        };
        assert!(matches!(
            detect_board(&tiny, &board, &DetectOptions::default()),
            Err(Rejection::ImageTooSmall { .. })
        ));
        let broken = GrayImage {
            width: 64,
            height: 48,
            data: vec![0; 10],
        };
        assert!(matches!(
            detect_board(&broken, &board, &DetectOptions::default()),
            Err(Rejection::InvalidImage { .. })
        ));
        let bad = BoardSpec::new(1, 9, 0.02);
        assert!(matches!(
            detect_board(&blank, &bad, &DetectOptions::default()),
            Err(Rejection::InvalidBoard { .. })
        ));
    }
}
