//! PNG and JPEG images to and from core image types.
