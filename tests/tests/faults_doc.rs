//! docs/faults.md is a promise: every row names the test that proves it. This test keeps
//! the promise checkable: each row must name at least one test, and each named test must
//! exist in the workspace as a `#[test]` function that is not `#[ignore]`d, so that
//! `cargo test --workspace` (and so CI) runs it.

use armd_tests::workspace::{files, root};
use std::collections::HashMap;
use std::path::PathBuf;

/// Every `.rs` file of the workspace, leaving out build output and the fuzz crates (a
/// workspace of their own, whose tests `cargo test --workspace` does not run).
fn rust_files() -> Vec<PathBuf> {
    files(&root(), ".rs")
        .into_iter()
        .filter(|f| !f.components().any(|c| c.as_os_str() == "fuzz"))
        .collect()
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Runs,
    Ignored,
}

/// Test functions by name: a `fn name(` whose attribute block holds `#[test]`.
fn test_functions() -> HashMap<String, (PathBuf, Kind)> {
    let mut tests = HashMap::new();
    for file in rust_files() {
        let text = std::fs::read_to_string(&file).expect("read source");
        for (name, kind) in scan(&text) {
            tests.insert(name, (file.clone(), kind));
        }
    }
    tests
}

/// The test functions of one source text.
fn scan(text: &str) -> Vec<(String, Kind)> {
    let mut found = Vec::new();
    let mut is_test = false;
    let mut ignored = false;
    for line in text.lines().map(str::trim) {
        if line.starts_with("#[") {
            is_test |= line == "#[test]";
            ignored |= line.starts_with("#[ignore");
            continue;
        }
        if is_test {
            if let Some(name) = fn_name(line) {
                let kind = if ignored { Kind::Ignored } else { Kind::Runs };
                found.push((name.to_string(), kind));
            }
        }
        if !line.starts_with("//") {
            is_test = false;
            ignored = false;
        }
    }
    found
}

fn fn_name(line: &str) -> Option<&str> {
    let rest = line
        .strip_prefix("fn ")
        .or_else(|| line.strip_prefix("async fn "))?;
    rest.split('(').next().map(str::trim)
}

/// The backticked names in the last column of each table row of docs/faults.md, with the
/// row's first cell for messages.
fn rows() -> Vec<(String, Vec<String>)> {
    let text = std::fs::read_to_string(root().join("docs/faults.md")).expect("docs/faults.md");
    let mut rows = Vec::new();
    for line in text.lines().map(str::trim) {
        if !line.starts_with('|') || line.starts_with("|---") || line.starts_with("| ---") {
            continue;
        }
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        if cells.len() < 3 || cells[0].eq_ignore_ascii_case("fault") {
            continue;
        }
        let last = cells[cells.len() - 1];
        let names = last
            .split('`')
            .skip(1)
            .step_by(2)
            .map(|s| s.trim_end_matches("()").to_string())
            .collect();
        rows.push((cells[0].to_string(), names));
    }
    rows
}

#[test]
fn every_row_of_the_fault_matrix_names_a_test_that_runs_in_ci() {
    let tests = test_functions();
    let rows = rows();
    assert!(
        rows.len() >= 30,
        "docs/faults.md has only {} rows: the matrix is incomplete",
        rows.len()
    );
    let mut problems = Vec::new();
    for (fault, names) in &rows {
        if names.is_empty() {
            problems.push(format!("row `{fault}` names no test"));
        }
        for name in names {
            match tests.get(name) {
                None => problems.push(format!(
                    "row `{fault}`: no #[test] fn {name} in the workspace"
                )),
                Some((file, Kind::Ignored)) => problems.push(format!(
                    "row `{fault}`: {name} in {} is #[ignore]d, so CI never runs it",
                    file.display()
                )),
                Some(_) => {}
            }
        }
    }
    assert!(
        problems.is_empty(),
        "docs/faults.md:\n{}",
        problems.join("\n")
    );
}

#[test]
fn the_scanner_finds_tests_and_tells_ignored_ones() {
    // The checker itself must not pass vacuously.
    let text = "#[test]\nfn plain() {}\n\n#[test]\n#[ignore = \"slow\"]\n// why\nfn skipped() {}\n\nfn helper() {}\n#[cfg(test)]\nfn not_a_test() {}\n";
    assert_eq!(
        scan(text),
        vec![
            ("plain".to_string(), Kind::Runs),
            ("skipped".to_string(), Kind::Ignored)
        ]
    );
    let tests = test_functions();
    let me = tests
        .get("every_row_of_the_fault_matrix_names_a_test_that_runs_in_ci")
        .expect("the scanner finds this file's test");
    assert_eq!(me.1, Kind::Runs);
    assert!(tests.len() > 100, "only {} tests found", tests.len());
}
