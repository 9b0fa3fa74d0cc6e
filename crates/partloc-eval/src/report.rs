//! Text table and error histogram of an [`EvalReport`].

use crate::evaluate::{EvalReport, Summary};
use partloc_core::image::RgbImage;
use std::fmt::Write as _;

fn pct(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{:.1}", 100.0 * x))
}

fn num(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{x:.digits$}"))
}

fn row(s: &mut String, name: &str, m: &Summary) {
    let _ = writeln!(
        s,
        "{:<8} {:>7} {:>9} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>9} {:>9} {:>9}",
        name,
        m.targets,
        m.estimated,
        pct(m.recall_add),
        pct(m.recall_adds),
        pct(m.recall_2deg_2mm),
        pct(m.recall_5deg_5mm),
        pct(m.ar_mssd),
        pct(m.ar_mspd),
        pct(m.ar_vsd),
        num(m.median_rot_deg, 2),
        num(m.median_trans_mm, 2),
        num(m.median_adds_mm, 2),
    );
}

/// A table with one row per object and one overall: targets, estimated instances, recalls in
/// percent (ADD < 0.1 d, ADD-S < 0.1 d, 2 deg 2 mm, 5 deg 5 mm, AR MSSD, AR MSPD, AR VSD when
/// computed) and medians.
pub fn format_table(report: &EvalReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<8} {:>7} {:>9} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>9} {:>9} {:>9}",
        "object",
        "targets",
        "estimated",
        "ADD%",
        "ADD-S%",
        "2deg2mm%",
        "5deg5mm%",
        "MSSD%",
        "MSPD%",
        "VSD%",
        "rot_deg",
        "trans_mm",
        "ADD-S_mm"
    );
    for (id, m) in &report.per_object {
        row(&mut s, &format!("obj {id}"), m);
    }
    row(&mut s, "all", &report.overall);
    let _ = writeln!(
        s,
        "{} estimates in the results; median time per image {} s over {} images; points: {:?}",
        report.n_estimates,
        num(report.median_time_per_image_s, 3),
        report.n_images_timed,
        report.points
    );
    s
}

/// A bar chart of `values` in `bins` equal bins over `[0, max)` (values at or above `max`
/// fall in the last bin, drawn in a darker colour), `width x height` pixels, white
/// background, with a red vertical marker at `marker` (e.g. the 0.1 d threshold) when it is
/// inside the range. Bars are scaled to the tallest bin; there is no text.
pub fn histogram(
    values: &[f64],
    bins: usize,
    max: f64,
    marker: Option<f64>,
    width: usize,
    height: usize,
) -> RgbImage {
    let bins = bins.max(1);
    let mut img = RgbImage {
        width,
        height,
        data: vec![[255, 255, 255]; width * height],
    };
    if width < 4 || height < 4 || !(max > 0.0 && max.is_finite()) {
        return img;
    }
    let mut count = vec![0usize; bins];
    for &v in values.iter().filter(|v| !v.is_nan()) {
        let b = ((v / max) * bins as f64).floor();
        let b = if b < 0.0 {
            0
        } else {
            (b as usize).min(bins - 1)
        };
        count[b] += 1;
    }
    let top = count.iter().copied().max().unwrap_or(0).max(1);
    let (x0, x1) = (2usize, width - 2);
    let (y_base, y_top) = (height - 3, 2usize);
    let plot_w = x1 - x0;
    let set = |img: &mut RgbImage, x: usize, y: usize, c: [u8; 3]| {
        if x < img.width && y < img.height {
            img.set(x, y, c);
        }
    };
    for (b, &c) in count.iter().enumerate() {
        let bx0 = x0 + b * plot_w / bins;
        let bx1 = (x0 + (b + 1) * plot_w / bins).max(bx0 + 1);
        let h = c * (y_base - y_top) / top;
        let colour = if b + 1 == bins {
            [40, 60, 120]
        } else {
            [70, 120, 200]
        };
        for x in bx0..bx1.saturating_sub(1).max(bx0 + 1) {
            for y in (y_base - h)..y_base {
                set(&mut img, x, y, colour);
            }
        }
    }
    // Axis.
    for x in x0..x1 {
        set(&mut img, x, y_base, [0, 0, 0]);
    }
    if let Some(m) = marker
        && m >= 0.0
        && m < max
    {
        let mx = x0 + ((m / max) * plot_w as f64) as usize;
        for y in y_top..y_base {
            set(&mut img, mx, y, [220, 30, 30]);
        }
    }
    img
}

/// Histogram of ADD-S in units of the object diameter over `[0, 0.5)` (25 bins, the last
/// collecting everything above), marker at the 0.1 d threshold; one value per estimated
/// instance (missing estimates are not drawn).
pub fn adds_histogram(report: &EvalReport, width: usize, height: usize) -> RgbImage {
    let v: Vec<f64> = report
        .per_target
        .iter()
        .map(|r| r.errors.adds_mm / r.diameter_mm)
        .collect();
    histogram(&v, 25, 0.5, Some(0.1), width, height)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_bar_heights_follow_counts() {
        let img = histogram(&[0.05, 0.05, 0.15, 9.0], 4, 0.4, Some(0.1), 100, 50);
        let blue_in_column = |x: usize| {
            (0..img.height)
                .filter(|&y| img.get(x, y) != [255, 255, 255] && img.get(x, y) != [0, 0, 0])
                .count()
        };
        // Bin 0 holds 2 values (full height), bins 1 and 3 one each, bin 2 none.
        let c0 = blue_in_column(10);
        let c1 = blue_in_column(35);
        let c2 = blue_in_column(60);
        let c3 = blue_in_column(85);
        assert_eq!(c0, 45);
        assert!((22..=23).contains(&c1), "{c1}");
        assert_eq!(c2, 0);
        assert_eq!(c3, c1);
        assert_eq!(img.get(x_of(0.1, 0.4, 100), 10), [220, 30, 30]);
    }

    fn x_of(v: f64, max: f64, width: usize) -> usize {
        2 + ((v / max) * (width - 4) as f64) as usize
    }
}
