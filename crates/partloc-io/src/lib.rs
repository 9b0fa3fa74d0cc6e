//! # partloc-io
//!
//! Readers and writers: PCD, PLY, STL, OBJ, depth PNG, images, camera YAML/JSON, BOP datasets.
