//! The workspace's own files, for the tests that read the source itself (`faults_doc.rs`,
//! `house.rs`).

use std::path::{Path, PathBuf};

/// The repository's root, the workspace's directory.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

/// Whether a directory is build output, version control or a virtualenv, never source.
fn not_source(name: &str) -> bool {
    matches!(name, "target" | ".git" | "node_modules") || name.starts_with(".venv")
}

/// Every file under `dir` whose name ends in `suffix`, leaving out build output, `.git`
/// and virtualenvs, sorted.
pub fn files(dir: &Path, suffix: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    collect(dir, suffix, &mut out);
    out.sort();
    out
}

fn collect(dir: &Path, suffix: &str, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("read_dir") {
        let path = entry.expect("dir entry").path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if path.is_dir() {
            if !not_source(name) {
                collect(&path, suffix, out);
            }
        } else if name.ends_with(suffix) {
            out.push(path);
        }
    }
}

/// The workspace's member directories, as the root `Cargo.toml`'s `members` lists them.
pub fn members() -> Vec<PathBuf> {
    let manifest = std::fs::read_to_string(root().join("Cargo.toml")).expect("Cargo.toml");
    let list = manifest
        .split_once("members = [")
        .and_then(|(_, rest)| rest.split_once(']'))
        .expect("a members list in Cargo.toml")
        .0;
    list.split('"')
        .skip(1)
        .step_by(2)
        .map(|m| root().join(m))
        .collect()
}

/// `path` relative to the root, for messages.
pub fn relative(path: &Path) -> String {
    path.strip_prefix(root())
        .unwrap_or(path)
        .display()
        .to_string()
}
