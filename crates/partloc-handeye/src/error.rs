//! Errors of the hand-eye crate.

/// Everything that can go wrong in PnP and hand-eye calibration. Messages name the image (by its
/// index in the input) and say what to change.
#[derive(Debug, thiserror::Error)]
pub enum HandEyeError {
    /// Robot poses and observations do not pair up.
    #[error(
        "{robot} robot poses but {observations} observations: every robot pose needs one \
         observation (use Observation::Missing for an image without a detection)"
    )]
    LengthMismatch {
        /// Number of robot poses.
        robot: usize,
        /// Number of observations.
        observations: usize,
    },
    /// Not enough usable poses for a method.
    #[error("only {got} usable poses; {method} needs at least {need}")]
    TooFewPoses {
        /// Usable poses.
        got: usize,
        /// Required poses.
        need: usize,
        /// The method that needs them.
        method: &'static str,
    },
    /// The robot motion does not determine the unknowns.
    #[error("degenerate robot motion: {0}")]
    DegenerateMotion(String),
    /// Invalid input (non-finite numbers and the like).
    #[error("invalid input: {0}")]
    InvalidInput(String),
    /// Invalid input to PnP.
    #[error("PnP input: {0}")]
    PnpInput(String),
    /// PnP found no pose for an image.
    #[error("PnP failed for image {index}: {reason}")]
    Pnp {
        /// Image index in the input.
        index: usize,
        /// Why.
        reason: String,
    },
    /// A method needs an input that was not given.
    #[error("{method} needs {what}")]
    MissingInput {
        /// Method name.
        method: &'static str,
        /// What is missing.
        what: &'static str,
    },
    /// A linear algebra step failed (singular system, non-finite numbers).
    #[error("numerical failure in {0}")]
    Numerical(String),
    /// Frame graph queries.
    #[error("frame graph: {0}")]
    Frames(String),
}
