//! PLY point clouds and meshes.
