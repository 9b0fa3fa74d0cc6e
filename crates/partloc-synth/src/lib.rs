//! # partloc-synth
//!
//! Synthetic RGB-D scenes: a depth renderer with a D415-like noise model, ground truth.
