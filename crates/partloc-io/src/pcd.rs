//! PCD point clouds (ascii, binary, binary_compressed).
