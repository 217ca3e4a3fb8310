//! The library returns its own errors: anyhow only at the binary's edge (`src/main.rs`),
//! and no `Result<_, String>` but clap's value parsers (`src/cli.rs`, clap's convention).

use std::path::Path;

fn sources(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn the_library_has_typed_errors() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    sources(&src, &mut files);
    assert!(files.len() > 10, "{files:?}");
    for file in files {
        let name = file.strip_prefix(&src).unwrap().display().to_string();
        let text = std::fs::read_to_string(&file).unwrap();
        if name != "main.rs" {
            assert!(!text.contains("anyhow"), "{name} uses anyhow");
        }
        if name != "cli.rs" {
            let stringly = text
                .lines()
                .any(|l| l.contains("Result<") && l.contains(", String>"));
            assert!(!stringly, "{name} has a Result<_, String>");
        }
    }
}
