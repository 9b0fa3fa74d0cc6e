//! Test support: where partloc's integration tests find the shared data sets.
//!
//! The real recordings (`shared/data`) and the benchmark sets (`shared/bench`) live next to the
//! repository, never inside it. Every test that reads them asks this crate for the folder, so that
//! the rule for finding them, and for what happens when they are missing, is written once.
//!
//! # Entry points
//! - [`data_dir`]: the real recordings, `$PARTLOC_DATA` or `<repo>/../shared/data`.
//! - [`bench_dir`]: the benchmark sets, `$PARTLOC_BENCH` or `<repo>/../shared/bench`.
//!
//! # Conventions
//! - A path in the environment variable is taken as given; a relative one is therefore relative
//!   to the test's working directory, which cargo sets to the tested package's folder. The CI
//!   script (`.ci/run`) passes absolute paths.
//! - The default is resolved from this crate's folder (`crates/partloc-testdata`), i.e. from the
//!   repository root, whichever package's test asks.
//! - Missing folder: with the environment variable `CI` set (to anything) the call panics, since
//!   in CI the real-data tests are mandatory; otherwise it prints a `skipping: ...` notice to
//!   stderr and returns `None`, and the test returns early.
//!
//! ```no_run
//! let Some(data) = partloc_testdata::data_dir() else { return };
//! let _cloud = data.join("some_recording.ply");
//! ```

use std::ffi::OsString;
use std::path::{Path, PathBuf};

/// One shared folder: the environment variable that names it and its default location.
#[derive(Debug, Clone, Copy)]
struct SharedFolder {
    /// Environment variable that overrides the default.
    var: &'static str,
    /// Default, relative to this crate's manifest folder.
    default_from_manifest: &'static str,
    /// What the folder holds, for the skip notice.
    what: &'static str,
}

const DATA: SharedFolder = SharedFolder {
    var: "PARTLOC_DATA",
    default_from_manifest: "../../../shared/data",
    what: "shared data",
};

const BENCH: SharedFolder = SharedFolder {
    var: "PARTLOC_BENCH",
    default_from_manifest: "../../../shared/bench",
    what: "shared bench",
};

/// The shared real-data folder (`$PARTLOC_DATA`, default `<repo>/../shared/data`).
///
/// `Some(path)` when it is a directory. When it is missing: panics if the environment variable
/// `CI` is set, otherwise prints `skipping: shared data not found at ...` to stderr and returns
/// `None`.
#[track_caller]
pub fn data_dir() -> Option<PathBuf> {
    shared_dir(DATA)
}

/// The shared benchmark folder (`$PARTLOC_BENCH`, default `<repo>/../shared/bench`).
///
/// Same rules as [`data_dir`]: `Some(path)` when it is a directory; when missing, a panic if
/// `CI` is set, else a `skipping: shared bench not found at ...` notice and `None`.
#[track_caller]
pub fn bench_dir() -> Option<PathBuf> {
    shared_dir(BENCH)
}

#[track_caller]
fn shared_dir(folder: SharedFolder) -> Option<PathBuf> {
    let path = chosen_path(folder, std::env::var_os(folder.var));
    existing_or_skip(folder, path, std::env::var_os("CI").is_some())
}

/// The folder to look at: the environment variable's value as given, else the default.
fn chosen_path(folder: SharedFolder, from_env: Option<OsString>) -> PathBuf {
    from_env
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join(folder.default_from_manifest))
}

/// `Some(path)` if it is a directory; else a panic under CI, or a skip notice and `None`.
#[track_caller]
fn existing_or_skip(folder: SharedFolder, path: PathBuf, ci: bool) -> Option<PathBuf> {
    if path.is_dir() {
        return Some(path);
    }
    if ci {
        panic!("{} folder {} missing", folder.var, path.display());
    }
    eprintln!("skipping: {} not found at {}", folder.what, path.display());
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A folder that exists wherever the tests run: this crate's own.
    fn existing() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
    }

    fn missing() -> PathBuf {
        existing().join("no-such-folder")
    }

    #[test]
    fn env_value_is_taken_as_given() {
        for folder in [DATA, BENCH] {
            assert_eq!(
                chosen_path(folder, Some(OsString::from("rel/dir"))),
                PathBuf::from("rel/dir")
            );
            assert_eq!(
                chosen_path(folder, Some(existing().into_os_string())),
                existing()
            );
        }
    }

    #[test]
    fn default_is_next_to_the_repository() {
        let repo_parent = existing().join("../../..");
        assert_eq!(chosen_path(DATA, None), repo_parent.join("shared/data"));
        assert_eq!(chosen_path(BENCH, None), repo_parent.join("shared/bench"));
        // The repository root is two levels up: its Cargo.toml declares the workspace.
        let root_manifest = std::fs::read_to_string(existing().join("../../Cargo.toml")).unwrap();
        assert!(root_manifest.contains("[workspace]"));
    }

    #[test]
    fn existing_folder_is_returned_with_or_without_ci() {
        for ci in [false, true] {
            assert_eq!(existing_or_skip(DATA, existing(), ci), Some(existing()));
            assert_eq!(existing_or_skip(BENCH, existing(), ci), Some(existing()));
        }
    }

    #[test]
    fn missing_folder_is_skipped_outside_ci() {
        assert_eq!(existing_or_skip(DATA, missing(), false), None);
        assert_eq!(existing_or_skip(BENCH, missing(), false), None);
    }

    #[test]
    #[should_panic(expected = "PARTLOC_DATA folder")]
    fn missing_data_folder_panics_under_ci() {
        existing_or_skip(DATA, missing(), true);
    }

    #[test]
    #[should_panic(expected = "PARTLOC_BENCH folder")]
    fn missing_bench_folder_panics_under_ci() {
        existing_or_skip(BENCH, missing(), true);
    }

    /// The public functions read the real environment. Environment variables are process-wide
    /// and tests run on parallel threads, so this is the only test that changes them (no other
    /// test here reads them); it puts back what it found.
    #[test]
    #[allow(unsafe_code)]
    fn public_functions_follow_the_environment() {
        let saved: Vec<(&str, Option<OsString>)> = ["PARTLOC_DATA", "PARTLOC_BENCH", "CI"]
            .into_iter()
            .map(|var| (var, std::env::var_os(var)))
            .collect();
        // SAFETY: no other thread of this test binary reads or writes the environment while this
        // test runs (the other tests call only the pure helpers above).
        let set = |var: &str, value: Option<&Path>| unsafe {
            match value {
                Some(v) => std::env::set_var(var, v),
                None => std::env::remove_var(var),
            }
        };

        let outcome = std::panic::catch_unwind(|| {
            set("CI", None);
            set("PARTLOC_DATA", Some(&existing()));
            set("PARTLOC_BENCH", Some(&existing()));
            assert_eq!(data_dir(), Some(existing()));
            assert_eq!(bench_dir(), Some(existing()));

            set("PARTLOC_DATA", Some(&missing()));
            set("PARTLOC_BENCH", Some(&missing()));
            assert_eq!(data_dir(), None);
            assert_eq!(bench_dir(), None);

            set("CI", Some(Path::new("1")));
            let data_panic = std::panic::catch_unwind(data_dir);
            let bench_panic = std::panic::catch_unwind(bench_dir);
            assert!(data_panic.is_err(), "data_dir must panic under CI");
            assert!(bench_panic.is_err(), "bench_dir must panic under CI");
        });

        for (var, value) in &saved {
            set(var, value.as_deref().map(Path::new));
        }
        if let Err(panic) = outcome {
            std::panic::resume_unwind(panic);
        }
    }
}
