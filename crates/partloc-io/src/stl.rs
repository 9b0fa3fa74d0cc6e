//! STL meshes (ascii and binary).
