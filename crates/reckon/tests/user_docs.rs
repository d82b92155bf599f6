//! The user documents say what reckon does now, not how it got there: none of them names an
//! issue, an issue number or a work session (the history belongs in `CHANGELOG.md`,
//! `docs/DESIGN.md` and the commit messages).

use std::path::{Path, PathBuf};

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .expect("repository root")
}

/// The documents written for users: README.md, the guide and the reference pages.
fn user_documents() -> Vec<PathBuf> {
    let root = repo_root();
    let mut docs: Vec<PathBuf> = [
        "README.md",
        "docs/formats.md",
        "docs/simulator.md",
        "docs/robot_localization.md",
        "docs/sensor-models.md",
    ]
    .iter()
    .map(|p| root.join(p))
    .collect();
    for e in std::fs::read_dir(root.join("docs/guide")).expect("docs/guide") {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "md") {
            docs.push(p);
        }
    }
    for e in std::fs::read_dir(root.join("docs/examples")).expect("docs/examples") {
        docs.push(e.unwrap().path());
    }
    docs
}

const ORDINALS: &[&str] = &[
    "first",
    "second",
    "third",
    "fourth",
    "fifth",
    "sixth",
    "seventh",
    "eighth",
    "ninth",
    "tenth",
    "eleventh",
    "twelfth",
    "thirteenth",
    "fourteenth",
    "fifteenth",
];

/// What in `text` reads as development history: `(line, the words)`.
fn history_mentions(text: &str) -> Vec<(usize, String)> {
    let mut found = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let lower = line.to_lowercase();
        let words: Vec<&str> = lower
            .split(|c: char| !(c.is_alphanumeric() || c == '#'))
            .filter(|w| !w.is_empty())
            .collect();
        for (k, w) in words.iter().enumerate() {
            let next = words.get(k + 1).copied().unwrap_or("");
            let hit = match *w {
                "issue" | "issues" => true,
                "session" | "sessions" => true,
                "stop" | "stops" => {
                    next.chars().next().is_some_and(|c| c.is_ascii_digit())
                        || (k > 0 && ORDINALS.contains(&words[k - 1]))
                }
                _ => {
                    w.starts_with('#') && w[1..].chars().next().is_some_and(|c| c.is_ascii_digit())
                }
            };
            if hit {
                found.push((i + 1, format!("{w} {next}").trim().to_string()));
            }
        }
    }
    found
}

#[test]
fn no_user_document_names_an_issue_or_a_work_session() {
    let root = repo_root();
    let mut bad = Vec::new();
    for doc in user_documents() {
        let text = std::fs::read_to_string(&doc).unwrap_or_else(|e| panic!("{doc:?}: {e}"));
        for (line, what) in history_mentions(&text) {
            bad.push(format!(
                "{}:{line}: {what}",
                doc.strip_prefix(&root).unwrap().display()
            ));
        }
    }
    assert!(
        bad.is_empty(),
        "user documents name issues, work sessions or their stops (move the history to \
         CHANGELOG.md or docs/DESIGN.md):\n{}",
        bad.join("\n")
    );
}

#[test]
fn the_history_check_finds_what_it_must_and_nothing_else() {
    let hits = |t: &str| history_mentions(t).len();
    assert_eq!(hits("measured at issue 16's ninth stop"), 2);
    assert_eq!(hits("until Issue #14 fixed it"), 2);
    assert_eq!(hits("see #12"), 1);
    assert_eq!(hits("stop 3 of the work session"), 2);
    assert_eq!(hits("at the seventh stop"), 1);
    assert_eq!(
        hits("the vehicle stops at 30 s; a stop of 5 s; GNSS stop"),
        0
    );
    assert_eq!(hits("# Heading\n## 2. Layout, 3 stops"), 0);
}

/// The README's two set-up commands: the lines of its first `$ cargo` console block.
fn readme_setup_commands() -> Vec<String> {
    let text = std::fs::read_to_string(repo_root().join("README.md")).unwrap();
    text.lines()
        .filter_map(|l| l.strip_prefix("$ cargo "))
        .map(|c| format!("cargo {c}"))
        .take(2)
        .collect()
}

#[test]
fn ci_runs_the_readme_test_command() {
    let setup = readme_setup_commands();
    assert_eq!(
        setup.len(),
        2,
        "README.md shows two set-up commands: {setup:?}"
    );
    assert!(
        setup[0].contains("-- demo"),
        "the first runs the demo: {}",
        setup[0]
    );
    assert!(
        setup[1].starts_with("cargo nextest run"),
        "the second runs the tests: {}",
        setup[1]
    );
    let ci = std::fs::read_to_string(repo_root().join(".ci/run")).unwrap();
    assert!(
        ci.lines().any(|l| l.trim() == setup[1]),
        ".ci/run does not run the README's test command `{}`",
        setup[1]
    );
}
