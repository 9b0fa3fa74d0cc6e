//! # partloc-cloud
//!
//! Point cloud processing: kd-tree, crop, voxel grid, outlier removal, plane segmentation, normals, FPFH, mesh sampling.
