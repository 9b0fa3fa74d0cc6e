//! Depth images (16-bit PNG) to organized clouds.
