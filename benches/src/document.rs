//! `BENCHMARKS.md` is the suite's, but some of its sections come from benches of their
//! own (the remote bench, the ROS 2 scripts, `benches/report.sh`), each naming the command
//! that made it. A suite run rewrites the file; [`keep_sections`] carries those sections
//! over, so that a full run does not drop them.

/// `new` (the suite's document), then every `## ` section of `old` (the file it replaces)
/// whose heading `new` does not have, in `old`'s order.
pub fn keep_sections(new: &str, old: &str) -> String {
    let headings: Vec<&str> = sections(new).iter().map(|s| heading(s)).collect();
    let kept: Vec<&str> = sections(old)
        .into_iter()
        .filter(|s| !headings.contains(&heading(s)))
        .collect();
    let mut out = new.trim_end().to_string();
    out.push('\n');
    for s in kept {
        out.push('\n');
        out.push_str(s.trim_end());
        out.push('\n');
    }
    out
}

/// The `## ` sections of `md`, each from its heading to the next (the text before the
/// first heading is none of them).
fn sections(md: &str) -> Vec<&str> {
    let mut starts: Vec<usize> = md.match_indices("\n## ").map(|(i, _)| i + 1).collect();
    if md.starts_with("## ") {
        starts.insert(0, 0);
    }
    let ends = starts.iter().skip(1).copied().chain([md.len()]);
    starts.iter().zip(ends).map(|(&a, b)| &md[a..b]).collect()
}

fn heading(section: &str) -> &str {
    section.lines().next().unwrap_or("").trim_end()
}

#[cfg(test)]
mod tests {
    use super::*;

    const OLD: &str = "# armd benchmarks\n\nold table\n\n## Targets\n\nold targets\n\n\
                       ## Context\n\nold context\n\n## Remote: armd over Zenoh\n\nremote \
                       table\n\n## ROS 2: arm-ros2 on DDS\n\nros table\n";
    const NEW: &str = "# armd benchmarks\n\nnew table\n\n## Targets\n\nnew targets\n\n\
                       ## Context\n\nnew context\n";

    #[test]
    fn a_suite_run_keeps_the_sections_it_does_not_write() {
        let md = keep_sections(NEW, OLD);
        assert_eq!(
            md,
            "# armd benchmarks\n\nnew table\n\n## Targets\n\nnew targets\n\n## Context\n\n\
             new context\n\n## Remote: armd over Zenoh\n\nremote table\n\n\
             ## ROS 2: arm-ros2 on DDS\n\nros table\n"
        );
    }

    #[test]
    fn the_sections_it_writes_are_its_own() {
        let md = keep_sections(NEW, OLD);
        assert!(!md.contains("old"), "{md}");
        assert_eq!(keep_sections(NEW, ""), NEW);
        assert_eq!(keep_sections(NEW, NEW), NEW);
    }

    #[test]
    fn a_kept_section_is_kept_once_and_whole() {
        let twice = keep_sections(&keep_sections(NEW, OLD), OLD);
        assert_eq!(twice, keep_sections(NEW, OLD));
        assert_eq!(sections(OLD).len(), 4);
        assert_eq!(heading(sections(OLD)[2]), "## Remote: armd over Zenoh");
    }
}
