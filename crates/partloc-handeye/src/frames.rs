//! Frame graph and rotation conversions.
