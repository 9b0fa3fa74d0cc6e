//! # partloc-calib
//!
//! Intrinsic camera calibration from checkerboard images: board detection with subpixel
//! corners, Zhang's closed-form initialisation, Levenberg–Marquardt refinement of intrinsics,
//! distortion and board poses, uncertainties, outlier handling, a report and diagnostic
//! pictures. Algorithms only: images come in as [`GrayImage`](partloc_core::image::GrayImage),
//! files are read and written by `partloc-io` (`camera_info::read_camera`,
//! `camera_info::write_ros_camera_info`, `image::write_png_rgb`).
//!
//! ## Entry points
//! - [`detect_board`]`(&GrayImage, &BoardSpec, &DetectOptions) -> Result<BoardDetection,
//!   Rejection>`: one image; the [`Rejection`] says why a board was not returned (no
//!   junctions, no grid, grids of other sizes, refinement failure).
//! - [`detect_all`]: many images in parallel (results in input order, deterministic).
//! - [`calibrate()`]`(&[View], width, height, &CalibrationOptions) -> Result<Calibration,
//!   CalibrationError>`: corners to camera. [`View::from_detection`] builds the views.
//! - [`calibrate_images`]: detection plus calibration, every image accounted for in the report.
//! - [`CalibrationReport`] (serde `Serialize`): per-view RMS, used/rejected views with reasons,
//!   parameters with standard deviations, overall RMS, distortion fold warning. Its `camera`
//!   key is what `partloc-io` reads back from partloc's JSON report.
//! - [`draw_detection`] / [`draw_board_detection`], [`calibration_coverage`] / [`coverage_picture`]: `RgbImage` pictures.
//! - [`ros_projection_matrix`]: the rectified projection matrix ROS writes (alpha = 0), for
//!   `partloc_io::camera_info::ros_camera_info_yaml_with_projection`.
//! - [`synthetic::render_board`]: rendered board images with exact corners, for tests.
//! - [`zhang`]: homographies, Zhang's closed form, poses from homographies.
//!
//! ## Conventions
//! - **Board and corner order** ([`BoardSpec`]): `cols x rows` *inner* corners (OpenCV
//!   `patternSize`); corner `i = r * cols + c` is at board point `(c * square, r * square, 0)`.
//!   The board frame is right-handed with z pointing into the board, away from the camera.
//!   Corner 0 is the corner at whose inner side the square between corners `0, 1, cols,
//!   cols + 1` is dark; for boards with `cols + rows` odd (8x9, 6x9, ...) this fixes the origin
//!   from the printed pattern, so the numbering is the same in every image whatever the board's
//!   rotation. Boards with `cols + rows` even are symmetric under a half turn; corner 0 is then
//!   the candidate nearest the image's top-left corner ([`BoardDetection::origin_from_colour`]
//!   is false).
//! - **Pixels**: the centre of the top-left pixel is `(0, 0)` (OpenCV convention); `u` to the
//!   right, `v` down.
//! - **Camera**: [`CameraModel`](partloc_core::camera::CameraModel), optical frame x right, y
//!   down, z forward; poses are `camera_from_board`.
//! - **Distortion order**: OpenCV's `k1 k2 p1 p2 k3` (`plumb_bob`), then `k4 k5 k6`
//!   (`rational_polynomial`). ROS keeps `k3 = 0` for plumb_bob
//!   ([`CalibrationOptions::ros_plumb_bob`], the default); OpenCV frees it
//!   ([`CalibrationOptions::opencv_plumb_bob`]).
//! - **RMS**: `sqrt(sum |r|^2 / N)` over corners (OpenCV's `calibrateCamera` value), pixels.
//! - **Units**: metres (square size, translations), radians.
//! - **Determinism**: no randomness in detection or calibration; parallel detection collects in
//!   input order.

pub mod board;
mod bundle;
pub mod calibrate;
pub mod detect;
pub mod pictures;
pub mod rectify;
pub mod synthetic;
pub mod zhang;

pub use board::BoardSpec;
pub use calibrate::{
    Calibration, CalibrationError, CalibrationOptions, CalibrationReport, MIN_VIEWS,
    ParameterEstimate, View, ViewReport, calibrate, calibrate_images, detect_all,
};
pub use detect::{BoardDetection, DetectOptions, Rejection, detect_board};
pub use pictures::{calibration_coverage, coverage_picture, draw_board_detection, draw_detection};
pub use rectify::ros_projection_matrix;
