//! Bar-chart pictures of pose errors, with a tiny built-in 5x7 bitmap font for the axis labels.
//!
//! [`error_histograms`] draws, per object, a histogram of the rotation error (degrees) and one
//! of the translation error (mm). Both columns share one range, a 1-2-5 step rounded up from
//! the 90th percentile of all values, so bars of different objects compare; values beyond the
//! range are collected in the last bin, drawn darker.

use partloc_core::image::RgbImage;

/// Glyph rows, 5 columns each (`#` = ink), for the characters the plots use.
fn glyph(c: char) -> [&'static str; 7] {
    match c.to_ascii_uppercase() {
        '0' => [
            " ### ", "#   #", "#  ##", "# # #", "##  #", "#   #", " ### ",
        ],
        '1' => [
            "  #  ", " ##  ", "  #  ", "  #  ", "  #  ", "  #  ", " ### ",
        ],
        '2' => [
            " ### ", "#   #", "    #", "   # ", "  #  ", " #   ", "#####",
        ],
        '3' => [
            "#####", "   # ", "  #  ", "   # ", "    #", "#   #", " ### ",
        ],
        '4' => [
            "   # ", "  ## ", " # # ", "#  # ", "#####", "   # ", "   # ",
        ],
        '5' => [
            "#####", "#    ", "#### ", "    #", "    #", "#   #", " ### ",
        ],
        '6' => [
            "  ## ", " #   ", "#    ", "#### ", "#   #", "#   #", " ### ",
        ],
        '7' => [
            "#####", "    #", "   # ", "  #  ", " #   ", " #   ", " #   ",
        ],
        '8' => [
            " ### ", "#   #", "#   #", " ### ", "#   #", "#   #", " ### ",
        ],
        '9' => [
            " ### ", "#   #", "#   #", " ####", "    #", "   # ", " ##  ",
        ],
        '.' => [
            "     ", "     ", "     ", "     ", "     ", " ##  ", " ##  ",
        ],
        '-' => [
            "     ", "     ", "     ", "#####", "     ", "     ", "     ",
        ],
        '=' => [
            "     ", "     ", "#####", "     ", "#####", "     ", "     ",
        ],
        '>' => [
            " #   ", "  #  ", "   # ", "    #", "   # ", "  #  ", " #   ",
        ],
        ':' => [
            "     ", " ##  ", " ##  ", "     ", " ##  ", " ##  ", "     ",
        ],
        'A' => [
            " ### ", "#   #", "#   #", "#####", "#   #", "#   #", "#   #",
        ],
        'B' => [
            "#### ", "#   #", "#   #", "#### ", "#   #", "#   #", "#### ",
        ],
        'C' => [
            " ### ", "#   #", "#    ", "#    ", "#    ", "#   #", " ### ",
        ],
        'D' => [
            "#### ", "#   #", "#   #", "#   #", "#   #", "#   #", "#### ",
        ],
        'E' => [
            "#####", "#    ", "#    ", "#### ", "#    ", "#    ", "#####",
        ],
        'G' => [
            " ### ", "#   #", "#    ", "# ###", "#   #", "#   #", " ####",
        ],
        'J' => [
            "  ###", "   # ", "   # ", "   # ", "   # ", "#  # ", " ##  ",
        ],
        'M' => [
            "#   #", "## ##", "# # #", "# # #", "#   #", "#   #", "#   #",
        ],
        'N' => [
            "#   #", "#   #", "##  #", "# # #", "#  ##", "#   #", "#   #",
        ],
        'O' => [
            " ### ", "#   #", "#   #", "#   #", "#   #", "#   #", " ### ",
        ],
        'R' => [
            "#### ", "#   #", "#   #", "#### ", "# #  ", "#  # ", "#   #",
        ],
        'S' => [
            " ####", "#    ", "#    ", " ### ", "    #", "    #", "#### ",
        ],
        'T' => [
            "#####", "  #  ", "  #  ", "  #  ", "  #  ", "  #  ", "  #  ",
        ],
        _ => ["     "; 7],
    }
}

/// Width of one character cell (5 columns plus 1 spacing) at `scale`.
pub fn text_width(text: &str, scale: usize) -> usize {
    text.chars().count() * 6 * scale
}

/// Writes `text` with its top-left corner at `(x, y)`, each font pixel `scale x scale` image
/// pixels. Characters outside the font (lower-case letters are drawn upper-case) are blank.
pub fn draw_text(
    image: &mut RgbImage,
    x: usize,
    y: usize,
    text: &str,
    colour: [u8; 3],
    scale: usize,
) {
    for (i, c) in text.chars().enumerate() {
        let g = glyph(c);
        for (row, bits) in g.iter().enumerate() {
            for (col, b) in bits.bytes().enumerate() {
                if b != b'#' {
                    continue;
                }
                for dy in 0..scale {
                    for dx in 0..scale {
                        let px = x + (i * 6 + col) * scale + dx;
                        let py = y + row * scale + dy;
                        if px < image.width && py < image.height {
                            image.set(px, py, colour);
                        }
                    }
                }
            }
        }
    }
}

/// Errors of one object for [`error_histograms`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ErrorGroup {
    /// Object id (shown as `OBJ n`).
    pub obj_id: u32,
    /// Rotation errors, degrees.
    pub rot_deg: Vec<f64>,
    /// Translation errors, millimetres.
    pub trans_mm: Vec<f64>,
}

/// Smallest 1, 2 or 5 times a power of ten at or above `v` (1 for `v <= 0` or NaN).
pub fn nice_ceil(v: f64) -> f64 {
    if !(v > 0.0 && v.is_finite()) {
        return 1.0;
    }
    let e = 10f64.powf(v.log10().floor());
    for m in [1.0, 2.0, 5.0, 10.0] {
        if m * e >= v * (1.0 - 1e-12) {
            return m * e;
        }
    }
    10.0 * e
}

/// Compact tick label: integers without decimals, others with at most two.
fn tick_label(v: f64) -> String {
    if (v - v.round()).abs() < 1e-9 {
        format!("{}", v.round() as i64)
    } else {
        let s = format!("{v:.2}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// Range of a histogram column: [`nice_ceil`] of the 90th percentile of `values` (finite
/// ones), at least `min`.
fn range_of(values: impl Iterator<Item = f64>, min: f64) -> f64 {
    let mut v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return min;
    }
    v.sort_unstable_by(f64::total_cmp);
    let p90 = v[(v.len() * 9 / 10).min(v.len() - 1)];
    nice_ceil(p90).max(min)
}

/// Bins of the histograms.
pub const BINS: usize = 20;
const PANEL_W: usize = 420;
const PANEL_H: usize = 170;
const SCALE: usize = 2;

/// Bin counts of `values` over `[0, max)` in `bins` bins; values at or above `max` go to the
/// last bin, negative ones to the first, NaN nowhere.
pub fn bin_counts(values: &[f64], max: f64, bins: usize) -> Vec<usize> {
    let mut count = vec![0usize; bins.max(1)];
    let n = count.len();
    for &v in values.iter().filter(|v| !v.is_nan()) {
        let b = (v / max * n as f64).floor();
        let b = if b < 0.0 { 0 } else { (b as usize).min(n - 1) };
        count[b] += 1;
    }
    count
}

/// One panel: title, bars, x-axis ticks with labels, and the tallest count.
fn draw_panel(img: &mut RgbImage, ox: usize, oy: usize, title: &str, values: &[f64], max: f64) {
    let ink = [20, 20, 20];
    let (plot_x0, plot_x1) = (ox + 40, ox + PANEL_W - 20);
    let (plot_y0, plot_y1) = (oy + 22, oy + PANEL_H - 30); // top, baseline
    draw_text(img, ox + 40, oy + 2, title, ink, SCALE);
    let counts = bin_counts(values, max, BINS);
    let top = counts.iter().copied().max().unwrap_or(0).max(1);
    let plot_w = plot_x1 - plot_x0;
    let plot_h = plot_y1 - plot_y0;
    for (b, &c) in counts.iter().enumerate() {
        let bx0 = plot_x0 + b * plot_w / BINS;
        let bx1 = plot_x0 + (b + 1) * plot_w / BINS - 1;
        let h = c * plot_h / top;
        let colour = if b + 1 == BINS {
            [40, 60, 120]
        } else {
            [70, 120, 200]
        };
        for x in bx0..bx1 {
            for y in (plot_y1 - h)..plot_y1 {
                img.set(x, y, colour);
            }
        }
    }
    // Axes, ticks at 0, 1/4, ... of the range, labels below.
    for x in plot_x0..=plot_x1 {
        img.set(x, plot_y1, ink);
    }
    for y in plot_y0..=plot_y1 {
        img.set(plot_x0, y, ink);
    }
    for k in 0..=4 {
        let x = plot_x0 + k * plot_w / 4;
        for y in plot_y1..plot_y1 + 5 {
            img.set(x, y, ink);
        }
        let label = tick_label(max * k as f64 / 4.0);
        let tw = text_width(&label, SCALE);
        let lx = if k == 4 {
            x.saturating_sub(tw)
        } else {
            x.saturating_sub(tw / 2)
        };
        draw_text(img, lx, plot_y1 + 8, &label, ink, SCALE);
    }
    // Tallest count at the top of the y axis.
    let label = top.to_string();
    let tw = text_width(&label, SCALE);
    draw_text(
        img,
        plot_x0.saturating_sub(tw + 4),
        plot_y0,
        &label,
        ink,
        SCALE,
    );
    for x in plot_x0.saturating_sub(3)..plot_x0 {
        img.set(x, plot_y0, ink);
    }
}

/// Histograms of rotation (left) and translation (right) error, one row per object, white
/// background; at most 40 rows are drawn (the rest are left out). An empty list gives a small
/// picture with the titles only.
pub fn error_histograms(groups: &[ErrorGroup]) -> RgbImage {
    let groups = &groups[..groups.len().min(40)];
    let rot_max = range_of(groups.iter().flat_map(|g| g.rot_deg.iter().copied()), 1.0);
    let trans_max = range_of(groups.iter().flat_map(|g| g.trans_mm.iter().copied()), 1.0);
    let header = 24;
    let width = 2 * PANEL_W;
    let height = header + PANEL_H * groups.len().max(1);
    let mut img = RgbImage {
        width,
        height,
        data: vec![[255, 255, 255]; width * height],
    };
    let ink = [20, 20, 20];
    draw_text(&mut img, 40, 4, "ROT ERR DEG", ink, SCALE);
    draw_text(&mut img, PANEL_W + 40, 4, "TRANS ERR MM", ink, SCALE);
    for (row, g) in groups.iter().enumerate() {
        let oy = header + row * PANEL_H;
        let title = format!("OBJ {}  N={}", g.obj_id, g.rot_deg.len());
        draw_panel(&mut img, 0, oy, &title, &g.rot_deg, rot_max);
        let title = format!("OBJ {}  N={}", g.obj_id, g.trans_mm.len());
        draw_panel(&mut img, PANEL_W, oy, &title, &g.trans_mm, trans_max);
        for x in 0..width {
            img.set(x, oy, [200, 200, 200]);
        }
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_ceil_steps_one_two_five() {
        assert_eq!(nice_ceil(0.0), 1.0);
        assert_eq!(nice_ceil(3.0), 5.0);
        assert_eq!(nice_ceil(5.0), 5.0);
        assert_eq!(nice_ceil(7.1), 10.0);
        assert_eq!(nice_ceil(0.13), 0.2);
        assert_eq!(nice_ceil(180.0), 200.0);
        assert_eq!(tick_label(2.5), "2.5");
        assert_eq!(tick_label(50.0), "50");
        assert_eq!(tick_label(0.05), "0.05");
    }

    #[test]
    fn bins_collect_overflow_in_the_last() {
        assert_eq!(
            bin_counts(&[0.0, 0.4, 0.5, 3.0, f64::NAN, -1.0], 1.0, 2),
            vec![3, 2]
        );
    }

    #[test]
    fn digits_are_drawn_and_distinct() {
        let mut seen = Vec::new();
        for c in "0123456789.-=>:ABCDEGJMNORST".chars() {
            let mut img = RgbImage::new(6, 7);
            draw_text(&mut img, 0, 0, &c.to_string(), [255, 255, 255], 1);
            let bits: Vec<bool> = img.data.iter().map(|p| p[0] > 0).collect();
            assert!(bits.iter().any(|&b| b), "{c} is blank");
            assert!(!seen.contains(&bits), "{c} looks like another glyph");
            seen.push(bits);
        }
        assert_eq!(text_width("12", 2), 24);
    }

    #[test]
    fn histogram_bars_follow_the_counts() {
        // Rotation errors 0.1 (x3) and 0.6 (x1) deg: range 1 deg (p90 = 0.6 -> 1), bins of
        // 0.05 deg: bin 2 holds 3 (full height), bin 12 holds 1 (a third of it).
        let g = ErrorGroup {
            obj_id: 1,
            rot_deg: vec![0.1, 0.1, 0.1, 0.6],
            trans_mm: vec![1.0, 2.0, 3.0, 4.0],
        };
        let img = error_histograms(&[g]);
        assert_eq!((img.width, img.height), (2 * PANEL_W, 24 + PANEL_H));
        let bar = [70, 120, 200];
        let column = |x: usize| (0..img.height).filter(|&y| img.get(x, y) == bar).count();
        let plot_w = PANEL_W - 60;
        let x_of_bin = |b: usize| 40 + b * plot_w / BINS + plot_w / BINS / 2;
        let full = column(x_of_bin(2));
        let third = column(x_of_bin(12));
        assert_eq!(full, PANEL_H - 52);
        assert_eq!(third, full / 3);
        assert_eq!(column(x_of_bin(5)), 0);
    }
}
