//! Errors of the registration entry points (bad input, never numerical failure: a registration
//! that does not converge is reported in its result, not as an error).

/// What is wrong with the input of a registration call.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RegistrationError {
    /// Two slices that must be parallel have different lengths.
    #[error("{what}: {got} entries for {expected} points")]
    LengthMismatch {
        /// Which argument (e.g. "target_normals").
        what: &'static str,
        /// Its length.
        got: usize,
        /// The number of points it must match.
        expected: usize,
    },
    /// A cloud or correspondence set is empty.
    #[error("{0} is empty")]
    Empty(&'static str),
    /// The chosen method needs normals that were not given.
    #[error("{method} needs {what}")]
    MissingNormals {
        /// The method that needs them.
        method: &'static str,
        /// Which normals ("target_normals", "source_normals").
        what: &'static str,
    },
    /// The nearest-neighbour index was not built over the given target points.
    #[error("target_index holds {index} points but target_points has {points}")]
    IndexMismatch {
        /// Points in the index.
        index: usize,
        /// Points in the target slice.
        points: usize,
    },
    /// A configuration field is out of its valid range.
    #[error("config field `{field}` = {value}: {reason}")]
    InvalidConfig {
        /// The field name.
        field: &'static str,
        /// Its value, printed.
        value: String,
        /// What is expected.
        reason: &'static str,
    },
    /// Fewer items than the method needs.
    #[error("{what}: {got} given, at least {needed} needed")]
    TooFew {
        /// What is counted.
        what: &'static str,
        /// How many there are.
        got: usize,
        /// How many are needed.
        needed: usize,
    },
    /// A correspondence refers to a point that does not exist.
    #[error(
        "correspondence {position} = ({source_index}, {target_index}) is out of range ({num_source} source, {num_target} target points)"
    )]
    CorrespondenceOutOfRange {
        /// Position in the correspondence list.
        position: usize,
        /// Its source index.
        source_index: usize,
        /// Its target index.
        target_index: usize,
        /// Number of source points.
        num_source: usize,
        /// Number of target points.
        num_target: usize,
    },
}

pub(crate) fn check_len(
    what: &'static str,
    got: usize,
    expected: usize,
) -> Result<(), RegistrationError> {
    if got == expected {
        Ok(())
    } else {
        Err(RegistrationError::LengthMismatch {
            what,
            got,
            expected,
        })
    }
}

pub(crate) fn check_positive(field: &'static str, value: f64) -> Result<(), RegistrationError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(RegistrationError::InvalidConfig {
            field,
            value: value.to_string(),
            reason: "must be a finite number > 0",
        })
    }
}

pub(crate) fn check_non_negative(field: &'static str, value: f64) -> Result<(), RegistrationError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(RegistrationError::InvalidConfig {
            field,
            value: value.to_string(),
            reason: "must be a finite number >= 0",
        })
    }
}
