//! # partloc-eval
//!
//! BOP pose-error metrics and recall tables, computed as the reference evaluator
//! (`shared/peers/bop_eval.py`) computes them, so that partloc's numbers can be compared with
//! published and peer results.
//!
//! ## Entry points
//! - [`evaluate()`]`(dataset, results, options) -> EvalReport`: per-object and overall recalls
//!   (ADD / ADD-S < 0.1 d, 2 deg 2 mm, 5 deg 5 mm, 10 deg 10 mm, AR MSSD, AR MSPD), medians and
//!   time; [`evaluate_with_models`] with models built once ([`load_models`]).
//! - [`metrics::pose_errors`]: rotation, translation, ADD, ADD-S, MSSD, MSPD of one estimate
//!   (and [`vsd::vsd_costs`] over [`vsd::render_depth`] for VSD)
//!   against one ground-truth pose; [`model::symmetry_transforms`] from `models_info.json`.
//! - [`report::format_table`] (text) and [`report::adds_histogram`] / [`report::histogram`]
//!   (an `RgbImage` bar chart; write it with `partloc_io::image::write_png_rgb`).
//! - [`perturb::perturbed_results`]: seeded results made from the ground truth (tests, demos).
//! - [`npsample::sample_surface`]: model surface samples identical to NumPy's
//!   `default_rng(seed)` sampling in `bop_eval.py`.
//!
//! ## Conventions
//! - Poses are `camera_from_model` in metres (as `partloc_io::bop` returns them); errors are
//!   reported in BOP's units: degrees, millimetres, pixels.
//! - Metric definitions, symmetry sampling (`ceil(pi / 0.01)` steps per continuous symmetry,
//!   composed with every discrete one), target selection (`visib_fract >= 0.1`, top
//!   `inst_count` estimates by score) and greedy matching follow `bop_eval.py`; see
//!   [`evaluate`](mod@crate::evaluate) module docs. VSD ([`vsd`], `EvalOptions::vsd`, off by
//!   default) ray casts the model through every pixel centre as `bop_eval.py` does with open3d
//!   (which it uses when open3d and OpenCV are installed).
//! - Model points: by default 2000 surface samples with NumPy's generator, seed 0, exactly the
//!   reference's points; or the mesh vertices. Model geometry is read in `f64`.
//! - Deterministic: target groups are evaluated in parallel but collected in order; sums run
//!   sequentially in target order.
//! - Where the inputs can differ from the reference's: `partloc_io` orthonormalises every
//!   rotation it reads (results CSV, `scene_gt.json`), `bop_eval.py` uses them as written, so a
//!   file with rotations rounded to `k` digits gives differences of about `10^-k` relative
//!   (files written by partloc carry full precision). The targets file is
//!   `SPLIT_targets_bop19.json` (`bop_eval.py`: always `test_targets_bop19.json`), and the
//!   MSPD width comes from the first image's camera (`bop_eval.py`: `camera.json`, else 640);
//!   both agree for BOP test splits with a `camera.json`.

pub mod evaluate;
pub mod metrics;
pub mod model;
pub mod npsample;
pub mod perturb;
pub mod report;
pub mod vsd;

pub use evaluate::{
    EvalOptions, EvalReport, Summary, TargetRecord, evaluate, evaluate_with_models, load_models,
};
pub use metrics::{PoseErrors, pose_errors};
pub use model::{EvalModel, ModelPoints};
pub use report::{adds_histogram, format_table, histogram};

use std::path::PathBuf;

/// Errors of the evaluation.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A target's object has no `models_info.json` entry.
    #[error("object {obj_id}: no entry in models/models_info.json")]
    MissingModelInfo {
        /// Object id.
        obj_id: u32,
    },
    /// A target refers to an image the dataset does not list.
    #[error("scene {scene_id} image {im_id}: not in the dataset")]
    MissingImage {
        /// Scene id.
        scene_id: u32,
        /// Image id.
        im_id: u32,
    },
    /// A model cannot be used.
    #[error("object {obj_id}: {reason}")]
    Model {
        /// Object id.
        obj_id: u32,
        /// What is wrong.
        reason: String,
    },
    /// A model file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A depth image could not be read (VSD).
    #[error(transparent)]
    Read(#[from] partloc_io::Error),
    /// A model file is malformed.
    #[error("{}: {source}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: partloc_io::FormatError,
    },
}
