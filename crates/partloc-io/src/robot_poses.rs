//! Robot pose files (CSV, JSON, YAML) in stated conventions.
