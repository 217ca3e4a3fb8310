//! The house rules that a reader of the source can check, checked here on the workspace's
//! files so that they stay kept: every library crate denies missing docs, every crate has a
//! README, libraries do without anyhow, no error is turned into a String by its Debug form,
//! and the tests' `signal` is defined once. Each failure names the file and line.

use armd_tests::workspace::{files, members, relative, root};
use std::path::{Path, PathBuf};

/// The library crates: every `src/lib.rs` of the repository (the fuzz crates' too).
fn library_crates() -> Vec<PathBuf> {
    files(&root(), "lib.rs")
        .into_iter()
        .filter(|f| f.parent().is_some_and(|d| d.ends_with("src")))
        .map(|f| f.parent().and_then(Path::parent).unwrap().to_path_buf())
        .collect()
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", relative(path)))
}

/// Fails with every finding, one `file:line: what` a line.
fn assert_none(rule: &str, findings: Vec<String>) {
    assert!(findings.is_empty(), "{rule}:\n{}", findings.join("\n"));
}

#[test]
fn every_library_crate_denies_missing_docs() {
    let crates = library_crates();
    assert!(
        crates.len() >= 10,
        "only {} library crates found",
        crates.len()
    );
    let findings = crates
        .iter()
        .map(|c| c.join("src/lib.rs"))
        .filter(|lib| {
            !read(lib)
                .lines()
                .any(|l| l.trim() == "#![deny(missing_docs)]")
        })
        .map(|lib| format!("{}:1: no #![deny(missing_docs)]", relative(&lib)))
        .collect();
    assert_none("every library crate's lib.rs denies missing docs", findings);
}

#[test]
fn every_workspace_crate_has_a_readme() {
    let crates = members();
    assert!(crates.len() >= 15, "only {} members found", crates.len());
    let findings = crates
        .iter()
        .filter(|c| !c.join("README.md").is_file())
        .map(|c| format!("{}/README.md: missing", relative(c)))
        .collect();
    assert_none(
        "every crate has a README (what it is, who may depend on it)",
        findings,
    );
}

/// The lines of `text` (numbered from 1) that are not comments.
fn code_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l))
        .filter(|(_, l)| !l.trim_start().starts_with("//"))
}

/// Whether `line` has `word` as a whole identifier.
fn has_word(line: &str, word: &str) -> bool {
    line.match_indices(word).any(|(i, _)| {
        let ident = |c: char| c.is_alphanumeric() || c == '_';
        let before = line[..i].chars().next_back().is_some_and(ident);
        let after = line[i + word.len()..].chars().next().is_some_and(ident);
        !before && !after
    })
}

#[test]
fn library_code_does_without_anyhow() {
    let mut findings = Vec::new();
    for krate in library_crates() {
        let src = krate.join("src");
        // A crate's binary (src/main.rs, src/bin/) is its edge, where anyhow may stay.
        let library = files(&src, ".rs")
            .into_iter()
            .filter(|f| f != &src.join("main.rs") && !f.starts_with(src.join("bin")));
        for file in library {
            for (n, line) in code_lines(&read(&file)) {
                if has_word(line, "anyhow") {
                    findings.push(format!("{}:{n}: {}", relative(&file), line.trim()));
                }
            }
        }
    }
    assert_none("libraries return typed errors, never anyhow", findings);
}

/// Whether a file is test code: under a `tests` directory, or a `tests.rs` module.
fn is_test_file(path: &Path) -> bool {
    path.file_name().is_some_and(|n| n == "tests.rs")
        || path
            .strip_prefix(root())
            .unwrap_or(path)
            .components()
            .any(|c| c.as_os_str() == "tests")
}

/// The lines of `text` outside its `#[cfg(test)] mod … { … }` blocks, numbered from 1.
fn non_test_lines(text: &str) -> Vec<(usize, &str)> {
    let mut out = Vec::new();
    let mut lines = code_lines(text).peekable();
    while let Some((n, line)) = lines.next() {
        let test_mod = line.trim() == "#[cfg(test)]"
            && lines
                .peek()
                .is_some_and(|(_, l)| l.trim_start().starts_with("mod ") && l.ends_with('{'));
        if !test_mod {
            out.push((n, line));
            continue;
        }
        // The block ends at the closing brace at the attribute's indentation.
        let close = format!("{}}}", &line[..line.len() - line.trim_start().len()]);
        for (_, l) in lines.by_ref() {
            if l == close {
                break;
            }
        }
    }
    out
}

/// Where `text` (one file's source, its test modules left out) formats an error's Debug
/// form into a String: a `format!` (or an `anyhow!`/`bail!`, whose error is only a string) of
/// `{e:?}`, `{err:?}`, `{error:?}`, or of the parameter of a `map_err` closure
/// (`map_err(|x| format!("{x:?}"))`).
fn debug_into_string(text: &str) -> Vec<(usize, String)> {
    let mut found = Vec::new();
    for (n, line) in non_test_lines(text) {
        let Some(at) = ["format!(", "anyhow!(", "bail!("]
            .iter()
            .filter_map(|m| line.find(m))
            .min()
        else {
            continue;
        };
        let mut names = vec!["e", "err", "error"];
        if let Some((_, closure)) = line[..at].rsplit_once("map_err(|") {
            names.push(closure.split('|').next().unwrap_or("").trim());
        }
        let call = &line[at..];
        let debug = |name: &str| {
            call.contains(&format!("{{{name}:?}}")) || call.contains(&format!("{{{name}:#?}}"))
        };
        if names.iter().any(|name| debug(name)) || call.contains("\"{:?}\", e)") {
            found.push((n, line.trim().to_string()));
        }
    }
    found
}

#[test]
fn no_error_becomes_a_string_by_its_debug_form() {
    let mut findings = Vec::new();
    for file in files(&root(), ".rs")
        .into_iter()
        .filter(|f| !is_test_file(f))
    {
        for (n, line) in debug_into_string(&read(&file)) {
            findings.push(format!("{}:{n}: {line}", relative(&file)));
        }
    }
    assert_none(
        "errors keep their type and source (#[source]), never format!(\"{e:?}\") into a String",
        findings,
    );
}

#[test]
fn the_debug_scanner_finds_what_it_must() {
    let text = "let a = format!(\"{e:?}\");\n\
                x.map_err(|bad| format!(\"open: {bad:?}\"))?;\n\
                // format!(\"{e:?}\") in a comment\n\
                let b = format!(\"{mode:?}\");\n\
                let q = names.map(|s| format!(\"{s:?}\"));\n\
                #[cfg(test)]\n\
                mod tests {\n\
                    fn f() { format!(\"{e:?}\"); }\n\
                }\n\
                #[cfg(test)]\n\
                mod tests_elsewhere;\n\
                let c = format!(\"{err:?}\");\n\
                x.map_err(|e| anyhow!(\"cannot: {e:?}\"))?;\n";
    let lines: Vec<usize> = debug_into_string(text).iter().map(|f| f.0).collect();
    assert_eq!(lines, [1, 2, 12, 13]);
}

#[test]
fn the_tests_signal_is_defined_once_in_tests_src() {
    let home = root().join("tests/src/lib.rs");
    let mut findings = Vec::new();
    for file in files(&root(), ".rs") {
        // A free function (methods that call it are indented).
        for (n, line) in code_lines(&read(&file)) {
            let free = line.starts_with("fn signal(") || line.starts_with("pub fn signal(");
            let kill =
                line.contains(concat!("libc::", "kill(")) && file.starts_with(root().join("tests"));
            if (free || kill) && file != home {
                findings.push(format!("{}:{n}: {}", relative(&file), line.trim()));
            }
        }
    }
    assert_none(
        "one `signal` (kill(2) of a test's child), in tests/src/lib.rs",
        findings,
    );
}
