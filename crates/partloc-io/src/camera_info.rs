//! Camera intrinsics files: ROS camera_info YAML, OpenCV FileStorage YAML, partloc JSON.
