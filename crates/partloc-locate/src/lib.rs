//! # partloc-locate
//!
//! The localization pipeline: filter, remove the table, features, global alignment, refinement, model selection, not-found decision.
