//! `partloc calibrate intrinsics` and `partloc calibrate handeye`.

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use partloc_calib::{
    BoardDetection, BoardSpec, Calibration, CalibrationOptions, CalibrationReport, DetectOptions,
    Rejection, View, ViewReport, calibrate, calibration_coverage, detect_board, draw_detection,
    ros_projection_matrix,
};
use partloc_core::Isometry3;
use partloc_core::camera::DistortionModel;
use partloc_core::image::GrayImage;
use partloc_handeye::frames::{Euler, euler_from_rotation, row_major, wxyz};
use partloc_handeye::{HandEyeOptions, HandEyeResult, Method, Observation, Setup};
use partloc_io::robot_poses::{PoseFormat, RosFrames};
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// `partloc calibrate`.
#[derive(Debug, clap::Args)]
pub struct CalibrateArgs {
    #[command(subcommand)]
    pub command: CalibrateCommand,
}

#[derive(Debug, clap::Subcommand)]
pub enum CalibrateCommand {
    /// Camera intrinsics (focal lengths, principal point, distortion) from checkerboard images;
    /// writes a ROS camera_info YAML.
    Intrinsics(IntrinsicsArgs),
    /// The camera's pose against the robot from robot poses and board images (or measured board
    /// poses); writes the partloc hand-eye JSON (T_base_camera for a fixed camera).
    Handeye(HandeyeArgs),
}

/// Distortion model to estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModelArg {
    /// k1 k2 p1 p2 k3 (ROS plumb_bob, OpenCV's default 5 coefficients).
    #[value(name = "plumb_bob", alias = "plumb-bob")]
    PlumbBob,
    /// k1 k2 p1 p2 k3 k4 k5 k6 (ROS rational_polynomial, for wide-angle lenses).
    #[value(name = "rational", alias = "rational_polynomial")]
    Rational,
}

#[derive(Debug, clap::Args)]
pub struct IntrinsicsArgs {
    /// Folder of board images (every .png, .jpg, .jpeg in it, in sorted name order).
    #[arg(long)]
    pub images: PathBuf,
    /// Board size in inner corners, COLSxROWS (OpenCV patternSize), e.g. 8x9.
    #[arg(long, value_parser = parse_board_size)]
    pub board: (usize, usize),
    /// Side of one square in metres, e.g. 0.010.
    #[arg(long)]
    pub square: f64,
    /// Distortion model.
    #[arg(long, value_enum, default_value = "plumb_bob")]
    pub model: ModelArg,
    /// Hold k3 at 0 (what ROS camera_calibration does for plumb_bob; fewer images need it).
    #[arg(long)]
    pub fix_k3: bool,
    /// Hold the tangential coefficients p1, p2 at 0.
    #[arg(long)]
    pub fix_tangential: bool,
    /// Keep every corner and view (no outlier rejection).
    #[arg(long)]
    pub keep_outliers: bool,
    /// Only use boards seen whole. By default a board partly hidden (by the robot, a hand, the
    /// image border) is used too: its visible corners are located on the board from the rest of
    /// the grid, and only measured corners enter the calibration.
    #[arg(long)]
    pub no_partial: bool,
    /// Output ROS camera_info YAML.
    #[arg(long)]
    pub out: PathBuf,
    /// camera_name written into the YAML.
    #[arg(long, default_value = "camera")]
    pub camera_name: String,
    /// Also write the full calibration report as JSON (readable as a camera file).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Folder for pictures: the detected corners of every image (`<image>_corners.png`) and
    /// where the corners fell on the sensor with their residuals x50 (`coverage.png`).
    #[arg(long)]
    pub report: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("observations").required(true).args(["images", "target_poses"])))]
pub struct HandeyeArgs {
    /// eye-to-hand (camera fixed in the cell, board on the tool) or eye-in-hand (camera on the
    /// tool, board fixed).
    #[arg(long, value_parser = parse_setup)]
    pub setup: Setup,
    /// Robot poses base_from_tcp (CSV, JSON or YAML, see --robot-pose-format); an `image`
    /// column pairs each pose with its image file (relative to the pose file or to --images).
    #[arg(long)]
    pub robot_poses: PathBuf,
    /// Convention of the pose numbers when the file does not say: t_m,q_wxyz, t_mm,q_wxyz,
    /// t_m,q_xyzw, t_m,rotvec, t_mm,zyx_deg, matrix, or abb, ros, ur, kuka.
    #[arg(long, value_parser = parse_pose_format)]
    pub robot_pose_format: Option<PoseFormat>,
    /// Folder of board images, one per robot pose (paired by the pose file's image column,
    /// else in sorted name order).
    #[arg(long)]
    pub images: Option<PathBuf>,
    /// Instead of images: measured board poses camera_from_target (OpenCV target2cam, the
    /// solvePnP result), one per robot pose, in the same file formats as the robot poses.
    #[arg(long)]
    pub target_poses: Option<PathBuf>,
    /// Convention of the target pose numbers when the file does not say.
    #[arg(long, value_parser = parse_pose_format)]
    pub target_pose_format: Option<PoseFormat>,
    /// Camera intrinsics (ROS camera_info YAML, OpenCV YAML, partloc JSON); needed with --images.
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// Board size in inner corners, COLSxROWS, e.g. 8x9 (with --images).
    #[arg(long, value_parser = parse_board_size)]
    pub board: Option<(usize, usize)>,
    /// Side of one square in metres (with --images).
    #[arg(long)]
    pub square: Option<f64>,
    /// Closed-form method that starts the refinement: shah, li, tsai_lenz, park_martin,
    /// daniilidis, or chain (the thesis method; needs --target-mount).
    #[arg(long, default_value = "shah", value_parser = parse_method)]
    pub method: Method,
    /// The known target mounting (eye-to-hand tcp_from_target, eye-in-hand base_from_target)
    /// as a transform SPEC of `partloc frames` (e.g. 't=0.025,-0.11,0.06;q_wxyz=0.5,0.5,-0.5,-0.5').
    #[arg(long, allow_hyphen_values = true)]
    pub target_mount: Option<String>,
    /// Skip the joint nonlinear refinement (report the closed-form result).
    #[arg(long)]
    pub no_refine: bool,
    /// Keep every pose (no outlier pose rejection).
    #[arg(long)]
    pub keep_outliers: bool,
    /// Skip the leave-one-out figures (one extra solve per pose).
    #[arg(long)]
    pub no_leave_one_out: bool,
    /// Output partloc hand-eye JSON.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write an easy_handeye-style ROS YAML.
    #[arg(long)]
    pub ros_yaml: Option<PathBuf>,
    /// Frame names of the ROS YAML: BASE,EFFECTOR,CAMERA,MARKER.
    #[arg(
        long,
        default_value = "base_link,tool0,camera_color_optical_frame,calib_board"
    )]
    pub ros_frames: String,
}

fn parse_board_size(s: &str) -> std::result::Result<(usize, usize), String> {
    let err = || format!("'{s}': expected COLSxROWS inner corners, e.g. 8x9");
    let (c, r) = s
        .to_ascii_lowercase()
        .split_once('x')
        .map(|(c, r)| (c.trim().to_string(), r.trim().to_string()))
        .ok_or_else(err)?;
    let c: usize = c.parse().map_err(|_| err())?;
    let r: usize = r.parse().map_err(|_| err())?;
    if c < 2 || r < 2 {
        return Err(format!("'{s}': a board needs at least 2x2 inner corners"));
    }
    Ok((c, r))
}

fn parse_setup(s: &str) -> std::result::Result<Setup, String> {
    s.parse()
}

fn parse_pose_format(s: &str) -> std::result::Result<PoseFormat, String> {
    s.parse()
}

fn parse_method(s: &str) -> std::result::Result<Method, String> {
    s.parse()
}

pub fn run(args: CalibrateArgs) -> Result<()> {
    match args.command {
        CalibrateCommand::Intrinsics(a) => intrinsics(a),
        CalibrateCommand::Handeye(a) => handeye(a),
    }
}

fn board_spec(size: (usize, usize), square: f64) -> Result<BoardSpec> {
    if !(square.is_finite() && square > 0.0) {
        bail!("--square must be a positive length in metres, got {square}");
    }
    if square > 0.5 {
        bail!("--square {square} m: the square size is in metres (e.g. 0.010 for 10 mm)");
    }
    Ok(BoardSpec::new(size.0, size.1, square))
}

/// Every PNG / JPEG in a folder, sorted by name.
fn list_images(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read the image folder {}", dir.display()))?;
    let mut files = Vec::new();
    for e in entries {
        let p = e
            .with_context(|| format!("cannot list {}", dir.display()))?
            .path();
        let ext = p
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        if p.is_file() && matches!(ext.as_deref(), Some("png" | "jpg" | "jpeg")) {
            files.push(p);
        }
    }
    files.sort();
    if files.is_empty() {
        bail!("no PNG or JPEG images in {}", dir.display());
    }
    Ok(files)
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

/// One image after detection.
struct Detected {
    name: String,
    width: usize,
    height: usize,
    /// Kept only when pictures are wanted.
    image: Option<GrayImage>,
    detection: std::result::Result<BoardDetection, Rejection>,
}

/// Reads the images and detects the board in each, in parallel (results in input order), with
/// a progress bar on stderr. An unreadable image is an error.
fn read_and_detect(
    files: &[PathBuf],
    board: &BoardSpec,
    keep: bool,
    partial: bool,
) -> Result<Vec<Detected>> {
    let bar = ProgressBar::new(files.len() as u64);
    if let Ok(style) =
        ProgressStyle::with_template("detecting the board {bar:40} {pos}/{len} images {eta}")
    {
        bar.set_style(style);
    }
    let opts = DetectOptions {
        allow_partial: partial,
        ..DetectOptions::default()
    };
    let out: Vec<Result<Detected>> = files
        .par_iter()
        .map(|f| {
            let img = partloc_io::image::read_gray(f)
                .with_context(|| format!("cannot read image {}", f.display()))?;
            let detection = detect_board(&img, board, &opts);
            bar.inc(1);
            Ok(Detected {
                name: file_name(f),
                width: img.width,
                height: img.height,
                image: keep.then_some(img),
                detection,
            })
        })
        .collect();
    bar.finish_and_clear();
    out.into_iter().collect()
}

fn unused_view(name: &str, why: String) -> ViewReport {
    ViewReport {
        name: name.to_string(),
        used: false,
        rejection: Some(why),
        rms_px: None,
        max_error_px: None,
        corners_used: 0,
        corners_dropped: 0,
        camera_from_board: None,
        pose_std: None,
    }
}

fn intrinsics(a: IntrinsicsArgs) -> Result<()> {
    let board = board_spec(a.board, a.square)?;
    let files = list_images(&a.images)?;
    eprintln!(
        "{} images in {}; board {}x{} inner corners, {} mm squares",
        files.len(),
        a.images.display(),
        board.cols,
        board.rows,
        board.square * 1e3
    );
    let detected = read_and_detect(&files, &board, a.report.is_some(), !a.no_partial)?;
    let (w, h) = (detected[0].width, detected[0].height);
    let mut views = Vec::new();
    // Per image: Ok(index into `views`) or why it is not used.
    let mut slot: Vec<std::result::Result<usize, String>> = Vec::new();
    for d in &detected {
        if (d.width, d.height) != (w, h) {
            slot.push(Err(format!(
                "image is {}x{}, the first image is {w}x{h}",
                d.width, d.height
            )));
            continue;
        }
        match &d.detection {
            Ok(det) => {
                slot.push(Ok(views.len()));
                views.push(View::from_detection(d.name.clone(), &board, det));
            }
            Err(e) => slot.push(Err(e.to_string())),
        }
    }
    if views.is_empty() {
        let mut msg = format!(
            "the {}x{} board was found in none of the {} images of {}",
            board.cols,
            board.rows,
            detected.len(),
            a.images.display()
        );
        for (d, s) in detected.iter().zip(&slot).take(5) {
            if let Err(why) = s {
                msg.push_str(&format!("\n  {}: {why}", d.name));
            }
        }
        msg.push_str("\n(check --board: COLSxROWS counts the inner corners, not the squares)");
        bail!(msg);
    }
    let mut opts = match a.model {
        ModelArg::PlumbBob => CalibrationOptions::opencv_plumb_bob(),
        ModelArg::Rational => CalibrationOptions::rational_polynomial(),
    };
    opts.fix_k3 = a.fix_k3;
    opts.fix_tangential = a.fix_tangential;
    opts.reject_outliers = !a.keep_outliers;
    let cal = calibrate(&views, w as u32, h as u32, &opts).with_context(|| {
        format!(
            "calibration from {} of the {} images failed",
            views.len(),
            detected.len()
        )
    })?;
    // The report in image order, detection failures included.
    let mut report = cal.report.clone();
    report.views = detected
        .iter()
        .zip(&slot)
        .map(|(d, s)| match s {
            Ok(vi) => cal.report.views[*vi].clone(),
            Err(why) => unused_view(&d.name, why.clone()),
        })
        .collect();
    report.views_total = detected.len();
    let projection = ros_projection_matrix(&cal.camera, 0.0);
    partloc_io::camera_info::write_ros_camera_info_with_projection(
        &a.out,
        &cal.camera,
        &a.camera_name,
        &projection,
    )
    .with_context(|| format!("cannot write {}", a.out.display()))?;
    print_intrinsics(&report, &opts);
    println!("wrote {}", a.out.display());
    if let Some(p) = &a.json {
        let mut v = serde_json::to_value(&report)?;
        if let Some(o) = v.as_object_mut() {
            o.insert("board".into(), serde_json::to_value(board)?);
            o.insert(
                "images_dir".into(),
                serde_json::Value::String(a.images.display().to_string()),
            );
            o.insert(
                "ros_projection_matrix".into(),
                serde_json::to_value(projection)?,
            );
        }
        std::fs::write(p, serde_json::to_string_pretty(&v)? + "\n")
            .with_context(|| format!("cannot write {}", p.display()))?;
        println!("wrote {}", p.display());
    }
    if let Some(dir) = &a.report {
        write_pictures(dir, &detected, &board, &cal)?;
        println!(
            "wrote {} corner pictures and coverage.png to {}",
            detected.iter().filter(|d| d.detection.is_ok()).count(),
            dir.display()
        );
    }
    Ok(())
}

fn write_pictures(
    dir: &Path,
    detected: &[Detected],
    board: &BoardSpec,
    cal: &Calibration,
) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    for d in detected {
        if let (Ok(det), Some(img)) = (&d.detection, &d.image) {
            let pic = draw_detection(img, &det.corners, board.cols, board.rows);
            let stem = Path::new(&d.name)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| d.name.clone());
            let p = dir.join(format!("{stem}_corners.png"));
            partloc_io::image::write_png_rgb(&p, &pic)
                .with_context(|| format!("cannot write {}", p.display()))?;
        }
    }
    let p = dir.join("coverage.png");
    partloc_io::image::write_png_rgb(&p, &calibration_coverage(cal, 50.0))
        .with_context(|| format!("cannot write {}", p.display()))?;
    Ok(())
}

fn print_intrinsics(r: &CalibrationReport, opts: &CalibrationOptions) {
    let used: Vec<&ViewReport> = r.views.iter().filter(|v| v.used).collect();
    println!(
        "used {} of {} images ({} corners), model {}{}{}",
        r.views_used,
        r.views_total,
        r.corners_used,
        r.distortion_model,
        if opts.fix_k3 && opts.model == DistortionModel::PlumbBob {
            ", k3 = 0"
        } else {
            ""
        },
        if opts.fix_tangential {
            ", p1 = p2 = 0"
        } else {
            ""
        }
    );
    let rejected: Vec<&ViewReport> = r.views.iter().filter(|v| !v.used).collect();
    if !rejected.is_empty() {
        println!("rejected {} images:", rejected.len());
        for v in rejected {
            println!(
                "  {}: {}",
                v.name,
                v.rejection.as_deref().unwrap_or("not used")
            );
        }
    }
    println!("parameters (value +- std):");
    for p in &r.parameters {
        match (p.fixed, p.std) {
            (true, _) => println!("  {:<3} {:>14.6}  (fixed)", p.name, p.value),
            (false, Some(s)) => println!("  {:<3} {:>14.6}  +- {s:.6}", p.name, p.value),
            (false, None) => println!("  {:<3} {:>14.6}", p.name, p.value),
        }
    }
    let c = &r.camera;
    println!(
        "fx {:.3} fy {:.3} cx {:.3} cy {:.3}, distortion [{}]",
        c.fx,
        c.fy,
        c.cx,
        c.cy,
        c.distortion
            .iter()
            .map(|v| format!("{v:.6}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!(
        "RMS reprojection error {:.4} px ({} iterations{})",
        r.rms_px,
        r.iterations,
        if r.converged { "" } else { ", NOT converged" }
    );
    println!("per image RMS (px):");
    for v in used {
        println!(
            "  {:<28} {:.4}  max {:.3}{}",
            v.name,
            v.rms_px.unwrap_or(f64::NAN),
            v.max_error_px.unwrap_or(f64::NAN),
            if v.corners_dropped > 0 {
                format!(" ({} outlier corners dropped)", v.corners_dropped)
            } else {
                String::new()
            }
        );
    }
    if let Some(wn) = &r.fold_warning {
        println!("WARNING: {wn}");
    }
}

// ---------------------------------------------------------------------------------------------
// Hand-eye
// ---------------------------------------------------------------------------------------------

/// The image of every robot pose: by the pose file's image column when every pose names one,
/// else the folder's images in sorted order (the counts must agree).
fn pair_images(
    poses: &partloc_io::robot_poses::RobotPoses,
    pose_file: &Path,
    dir: &Path,
) -> Result<Vec<PathBuf>> {
    let named = poses.poses.iter().filter(|p| p.image.is_some()).count();
    if named == 0 {
        let files = list_images(dir)?;
        if files.len() != poses.poses.len() {
            bail!(
                "{} robot poses in {} but {} images in {} (without an image column the poses \
                 and the sorted images are paired one to one)",
                poses.poses.len(),
                pose_file.display(),
                files.len(),
                dir.display()
            );
        }
        return Ok(files);
    }
    if named != poses.poses.len() {
        bail!(
            "{}: {} of {} poses name an image; name one for every pose or for none",
            pose_file.display(),
            named,
            poses.poses.len()
        );
    }
    let pose_dir = pose_file.parent().unwrap_or(Path::new("."));
    poses
        .poses
        .iter()
        .map(|p| {
            let name = p.image.as_deref().unwrap_or_default();
            let rel = Path::new(name);
            let candidates = [
                rel.to_path_buf(),
                pose_dir.join(rel),
                dir.join(rel),
                dir.join(rel.file_name().unwrap_or_default()),
            ];
            let found = if rel.is_absolute() {
                rel.is_file().then(|| rel.to_path_buf())
            } else {
                candidates[1..].iter().find(|c| c.is_file()).cloned()
            };
            found.with_context(|| {
                format!(
                    "{}: pose {} names image '{name}', found neither next to the pose file nor \
                     in {}",
                    pose_file.display(),
                    p.index,
                    dir.display()
                )
            })
        })
        .collect()
}

fn handeye(a: HandeyeArgs) -> Result<()> {
    let robot = partloc_io::robot_poses::read_robot_poses(&a.robot_poses, a.robot_pose_format)
        .with_context(|| format!("cannot read robot poses {}", a.robot_poses.display()))?;
    if robot.poses.is_empty() {
        bail!("{}: no robot poses", a.robot_poses.display());
    }
    eprintln!(
        "{} robot poses from {} (format {}, translations in {})",
        robot.poses.len(),
        a.robot_poses.display(),
        robot.format,
        robot.unit
    );
    let robot_tf = robot.transforms();
    let mut names: Vec<String> = robot
        .poses
        .iter()
        .map(|p| format!("pose {}", p.index))
        .collect();
    let camera = match &a.camera {
        Some(p) => Some(
            partloc_io::camera_info::read_camera(p)
                .with_context(|| format!("cannot read camera {}", p.display()))?,
        ),
        None => None,
    };
    let observations: Vec<Observation> = if let Some(dir) = &a.images {
        let camera = camera
            .as_ref()
            .context("--images needs --camera (the intrinsics)")?;
        let size = a.board.context("--images needs --board COLSxROWS")?;
        let square = a.square.context("--images needs --square (metres)")?;
        let board = board_spec(size, square)?;
        if !board.origin_from_colour() {
            eprintln!(
                "warning: a {}x{} board looks the same after a half turn; corner 0 is taken \
                 nearest the image's top-left corner, which is only safe when the board never \
                 turns by more than 90 deg in the image (use a board with cols + rows odd)",
                board.cols, board.rows
            );
        }
        let files = pair_images(&robot, &a.robot_poses, dir)?;
        let detected = read_and_detect(&files, &board, false, false)?;
        let mut obs = Vec::with_capacity(detected.len());
        for (k, d) in detected.iter().enumerate() {
            names[k] = format!("pose {} ({})", robot.poses[k].index, d.name);
            if (d.width as u32, d.height as u32) != (camera.width, camera.height) {
                bail!(
                    "image {} is {}x{} but the camera file is for {}x{}",
                    files[k].display(),
                    d.width,
                    d.height,
                    camera.width,
                    camera.height
                );
            }
            match &d.detection {
                Ok(det) => {
                    let v = View::from_detection(d.name.clone(), &board, det);
                    obs.push(Observation::Corners {
                        object_points: v.object_points,
                        image_points: v.image_points,
                    });
                }
                Err(e) => {
                    eprintln!("  {}: board not found ({e}); pose skipped", d.name);
                    obs.push(Observation::Missing);
                }
            }
        }
        let found = obs
            .iter()
            .filter(|o| !matches!(o, Observation::Missing))
            .count();
        eprintln!("board found in {found} of {} images", obs.len());
        if found == 0 {
            bail!(
                "the {}x{} board was found in none of the {} images (check --board: inner corners)",
                board.cols,
                board.rows,
                obs.len()
            );
        }
        obs
    } else if let Some(tp) = &a.target_poses {
        let targets = partloc_io::robot_poses::read_robot_poses(tp, a.target_pose_format)
            .with_context(|| format!("cannot read target poses {}", tp.display()))?;
        if targets.poses.len() != robot.poses.len() {
            bail!(
                "{} robot poses in {} but {} target poses in {} (paired one to one in file order)",
                robot.poses.len(),
                a.robot_poses.display(),
                targets.poses.len(),
                tp.display()
            );
        }
        targets
            .transforms()
            .into_iter()
            .map(Observation::TargetPose)
            .collect()
    } else {
        bail!("give --images (with --camera, --board, --square) or --target-poses");
    };
    let mut opts = HandEyeOptions {
        method: a.method,
        refine: !a.no_refine,
        leave_one_out: !a.no_leave_one_out,
        ..HandEyeOptions::default()
    };
    if a.keep_outliers {
        opts.outlier_rejection = None;
    }
    if let Some(spec) = &a.target_mount {
        opts.known_target_mount = Some(
            crate::cmd_frames::parse_transform(spec)
                .with_context(|| format!("--target-mount '{spec}'"))?,
        );
    }
    // PnP needs intrinsics only with corners; with target poses any valid camera will do.
    let cam = camera.unwrap_or_else(|| {
        partloc_core::camera::CameraModel::pinhole(640, 480, 500.0, 500.0, 320.0, 240.0)
    });
    let result = partloc_handeye::calibrate_handeye(a.setup, &robot_tf, &observations, &cam, &opts)
        .map_err(|e| {
            let hint = match e {
                partloc_handeye::HandEyeError::DegenerateMotion(_) => {
                    "\n(Method::Chain is `--method chain --target-mount SPEC` on the command line)"
                }
                _ => "",
            };
            anyhow::anyhow!("hand-eye calibration failed: {e}{hint}")
        })?;
    let record = result.to_record();
    partloc_io::robot_poses::write_handeye_json(&a.out, &record)
        .with_context(|| format!("cannot write {}", a.out.display()))?;
    print_handeye(&result, &names);
    println!("wrote {}", a.out.display());
    if let Some(p) = &a.ros_yaml {
        let f: Vec<&str> = a.ros_frames.split(',').map(str::trim).collect();
        let [base, eff, cam, marker] = f.as_slice() else {
            bail!(
                "--ros-frames '{}': expected BASE,EFFECTOR,CAMERA,MARKER",
                a.ros_frames
            );
        };
        let frames = RosFrames {
            robot_base_frame: base.to_string(),
            robot_effector_frame: eff.to_string(),
            tracking_base_frame: cam.to_string(),
            tracking_marker_frame: marker.to_string(),
        };
        partloc_io::robot_poses::write_handeye_ros_yaml(p, &record, &frames)
            .with_context(|| format!("cannot write {}", p.display()))?;
        println!("wrote {}", p.display());
    }
    Ok(())
}

fn print_pose(label: &str, t: &Isometry3) {
    println!("{label}:");
    let m = row_major(t);
    for r in 0..4 {
        println!(
            "  [{:>12.6}, {:>12.6}, {:>12.6}, {:>12.6}]",
            m[4 * r],
            m[4 * r + 1],
            m[4 * r + 2],
            m[4 * r + 3]
        );
    }
    let v = t.translation.vector;
    let q = wxyz(&t.rotation);
    let e = euler_from_rotation(Euler::Rpy, &t.rotation).map(f64::to_degrees);
    println!(
        "  t = [{:.6}, {:.6}, {:.6}] m, q_wxyz = [{:.9}, {:.9}, {:.9}, {:.9}], rpy = [{:.4}, {:.4}, {:.4}] deg",
        v.x, v.y, v.z, q[0], q[1], q[2], q[3], e[0], e[1], e[2]
    );
}

fn print_handeye(r: &HandEyeResult, names: &[String]) {
    let (cp, cc) = r.setup.camera_mount_frames();
    let (tp, tc) = r.setup.target_mount_frames();
    println!("set-up {}, method {}", r.setup.name(), r.method_label());
    print_pose(&format!("T_{cp}_{cc} ({cp}_from_{cc})"), &r.camera_mount);
    if let Some(s) = &r.camera_mount_std {
        println!(
            "  std: rotation [{:.4}, {:.4}, {:.4}] deg, translation [{:.3}, {:.3}, {:.3}] mm",
            s.rotation_rad[0].to_degrees(),
            s.rotation_rad[1].to_degrees(),
            s.rotation_rad[2].to_degrees(),
            s.translation_m[0] * 1e3,
            s.translation_m[1] * 1e3,
            s.translation_m[2] * 1e3
        );
    }
    print_pose(&format!("T_{tp}_{tc} ({tp}_from_{tc})"), &r.target_mount);
    if let Some(s) = &r.target_mount_std {
        println!(
            "  std: rotation [{:.4}, {:.4}, {:.4}] deg, translation [{:.3}, {:.3}, {:.3}] mm",
            s.rotation_rad[0].to_degrees(),
            s.rotation_rad[1].to_degrees(),
            s.rotation_rad[2].to_degrees(),
            s.translation_m[0] * 1e3,
            s.translation_m[1] * 1e3,
            s.translation_m[2] * 1e3
        );
    }
    let d = &r.diagnostics;
    let name = |i: usize| names.get(i).cloned().unwrap_or_else(|| format!("pose {i}"));
    println!(
        "poses used {} of {}",
        d.used.len(),
        d.used.len() + d.skipped.len()
    );
    for (i, why) in &d.skipped {
        println!("  skipped {}: {why}", name(*i));
    }
    println!(
        "per-pose residuals: rotation RMS {:.4} deg, translation RMS {:.3} mm{}",
        d.rotation_rms_deg,
        d.translation_rms_mm,
        d.reprojection_rms_px
            .map(|v| format!(", reprojection RMS {v:.3} px"))
            .unwrap_or_default()
    );
    if let Some(w) = d
        .per_pose
        .iter()
        .max_by(|a, b| a.translation_mm.total_cmp(&b.translation_mm))
    {
        println!(
            "  worst: {} with {:.4} deg, {:.3} mm{}",
            name(w.index),
            w.rotation_deg,
            w.translation_mm,
            w.reprojection_rms_px
                .map(|v| format!(", {v:.3} px"))
                .unwrap_or_default()
        );
    }
    let rep = &d.repeatability;
    println!(
        "repeatability of the per-pose {cp}_from_{cc} ({} samples): position sd [{:.3}, {:.3}, {:.3}] mm, rotation RMS {:.4} deg, max {:.4} deg",
        rep.count,
        rep.position_sd_m[0] * 1e3,
        rep.position_sd_m[1] * 1e3,
        rep.position_sd_m[2] * 1e3,
        rep.rotation_rms_deg,
        rep.rotation_max_deg
    );
    if let Some(l) = &d.leave_one_out {
        println!(
            "leave-one-out: change max {:.4} deg / {:.3} mm, RMS {:.4} deg / {:.3} mm; jackknife sd [{:.4}, {:.4}, {:.4}] deg, [{:.3}, {:.3}, {:.3}] mm",
            l.max_change_deg,
            l.max_change_mm,
            l.rms_change_deg,
            l.rms_change_mm,
            l.jackknife_rotation_sd_deg[0],
            l.jackknife_rotation_sd_deg[1],
            l.jackknife_rotation_sd_deg[2],
            l.jackknife_translation_sd_mm[0],
            l.jackknife_translation_sd_mm[1],
            l.jackknife_translation_sd_mm[2]
        );
    }
    for e in &r.estimates {
        match &e.error {
            Some(err) => println!("  {:<12} failed: {err}", e.method.name()),
            None => {
                let (dr, dt) =
                    partloc_handeye::geometry::pose_distance(&e.camera_mount, &r.camera_mount);
                println!(
                    "  {:<12} differs from the result by {:.4} deg, {:.3} mm",
                    e.method.name(),
                    dr.to_degrees(),
                    dt * 1e3
                );
            }
        }
    }
    for w in &d.warnings {
        println!("WARNING: {w}");
    }
}
