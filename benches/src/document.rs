//! `BENCHMARKS.md` is the suite's, but some of its sections come from benches of their
//! own (the remote bench, the ROS 2 scripts, `benches/report.sh`), each naming the command
//! that made it. A suite run rewrites the file; [`keep_sections`] carries those sections
//! over, so that a full run does not drop them. A bench that writes one section of its own
//! (the motion bench) puts it in with [`replace_section`].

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

/// `md` with its `## ` section of `section`'s heading replaced by `section`, in place, or
/// `section` added at the end when `md` has none; every other byte of `md` is kept.
pub fn replace_section(md: &str, section: &str) -> String {
    let section = format!("{}\n", section.trim_end());
    let ours = heading(&section);
    let Some(old) = sections(md).into_iter().find(|s| heading(s) == ours) else {
        let mut out = md.trim_end().to_string();
        if !out.is_empty() {
            out.push_str("\n\n");
        }
        out.push_str(&section);
        return out;
    };
    // `old` is a slice of `md`: its offset locates it.
    let start = old.as_ptr() as usize - md.as_ptr() as usize;
    let end = start + old.len();
    // The blank line before the next heading stays.
    let gap = if end < md.len() { "\n" } else { "" };
    format!("{}{section}{gap}{}", &md[..start], &md[end..])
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
    fn a_replaced_section_changes_in_place_and_nothing_else() {
        let md = replace_section(OLD, "## Context\n\nnew context\n\n");
        assert_eq!(md, OLD.replace("old context", "new context"));
        assert_eq!(replace_section(&md, "## Context\n\nnew context\n"), md);
        let last = replace_section(OLD, "## ROS 2: arm-ros2 on DDS\n\nnew ros\n");
        assert_eq!(last, OLD.replace("ros table", "new ros"));
    }

    #[test]
    fn a_new_section_goes_at_the_end() {
        let md = replace_section(OLD, "## Motion\n\nmotion table");
        assert_eq!(md, format!("{OLD}\n## Motion\n\nmotion table\n"));
        assert_eq!(replace_section("", "## Motion\n\nx\n"), "## Motion\n\nx\n");
        // A suite run keeps it.
        assert!(keep_sections(NEW, &md).ends_with("## Motion\n\nmotion table\n"));
    }

    #[test]
    fn a_kept_section_is_kept_once_and_whole() {
        let twice = keep_sections(&keep_sections(NEW, OLD), OLD);
        assert_eq!(twice, keep_sections(NEW, OLD));
        assert_eq!(sections(OLD).len(), 4);
        assert_eq!(heading(sections(OLD)[2]), "## Remote: armd over Zenoh");
    }
}
