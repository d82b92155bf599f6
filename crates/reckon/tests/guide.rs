//! The commands of the user documents (README.md and every chapter of `docs/guide/`), run
//! against the built `reckon` so that what the documents show cannot drift from what reckon
//! does.
//!
//! A document marks what the test runs with fenced blocks:
//!
//! - ```` ```console ```` holds commands, each on a line starting with `$ reckon ` (or
//!   `$ NAME=value reckon `; a trailing
//!   `\` continues it on the next line), each followed by lines of the output it prints. The
//!   command runs through `sh -c` in a fresh folder per document, with the built binary first
//!   on `PATH`, and must exit 0. Every output line shown must be a line of what it printed
//!   (stdout or stderr; runs of spaces count as one; `...` or `…` inside a line stands for any
//!   text, a line of only `...` or `…` for lines left out).
//! - Words after `console` in the fence's info string set options: `exit=N` (the command must
//!   exit with N instead), `real-data` (reads the shared real recordings, linked as `data/` in
//!   the folder; skipped, with a note, when `RECKON_TEST_DATA` is unset; the repository's
//!   `docs/` is linked there too, for `docs/examples/…`), and `not-run: REASON`
//!   (shown, not run, e.g. the set-up commands themselves or commands that need a live ROS 2
//!   graph; the reason must be given).
//! - ```` ```toml file=NAME ```` (any language) writes the block's text to `NAME` in the
//!   folder at that point, so a later command reads exactly the file the document shows.
//!
//! One test per document; every document in `docs/guide/` must have one.

use std::path::{Path, PathBuf};
use std::process::Command;

/// What a fenced block asks of the test.
#[derive(Debug)]
enum Block {
    /// Commands to run, with the output each must print.
    Console {
        line: usize,
        commands: Vec<Step>,
        exit: i32,
        real_data: bool,
        not_run: Option<String>,
    },
    /// A file to write before the commands after it.
    File { name: String, text: String },
}

/// One command of a console block and the output lines the document shows for it.
#[derive(Debug)]
struct Step {
    line: usize,
    command: String,
    expected: Vec<String>,
}

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .expect("repository root")
}

/// The blocks of a Markdown document the test acts on, in order.
fn parse(doc: &str, name: &str) -> Vec<Block> {
    let mut blocks = Vec::new();
    let mut lines = doc.lines().enumerate();
    while let Some((i, line)) = lines.next() {
        let Some(info) = line.strip_prefix("```") else {
            continue;
        };
        let info = info.trim();
        let mut body = Vec::new();
        let mut closed = false;
        for (j, l) in lines.by_ref() {
            if l.trim_start().starts_with("```") {
                closed = true;
                break;
            }
            body.push((j + 1, l));
        }
        assert!(
            closed,
            "{name}:{}: the block opened here is never closed",
            i + 1
        );
        let mut words = info.split_whitespace();
        let lang = words.next().unwrap_or("");
        let rest: Vec<&str> = words.collect();
        if let Some(file) = rest.iter().find_map(|w| w.strip_prefix("file=")) {
            let mut text: String = body.iter().map(|(_, l)| format!("{l}\n")).collect();
            if text.is_empty() {
                text.push('\n');
            }
            blocks.push(Block::File {
                name: file.to_string(),
                text,
            });
            continue;
        }
        if lang != "console" {
            continue;
        }
        let options = rest.join(" ");
        let not_run = options.find("not-run:").map(|at| {
            let reason = options[at + "not-run:".len()..].trim().to_string();
            assert!(
                !reason.is_empty(),
                "{name}:{}: a not-run block must say why it is not run",
                i + 1
            );
            reason
        });
        let exit = rest
            .iter()
            .find_map(|w| w.strip_prefix("exit="))
            .map(|v| {
                v.parse()
                    .unwrap_or_else(|_| panic!("{name}:{}: exit={v} is not a number", i + 1))
            })
            .unwrap_or(0);
        let real_data = rest.contains(&"real-data");
        let mut commands: Vec<Step> = Vec::new();
        let mut continued = false;
        for (j, l) in body {
            if continued {
                let step = commands.last_mut().expect("a command being continued");
                step.command.push('\n');
                step.command.push_str(l);
                continued = l.ends_with('\\');
            } else if let Some(cmd) = l.strip_prefix("$ ") {
                commands.push(Step {
                    line: j,
                    command: cmd.to_string(),
                    expected: Vec::new(),
                });
                continued = cmd.ends_with('\\');
            } else {
                let step = commands.last_mut().unwrap_or_else(|| {
                    panic!("{name}:{j}: a console block must start with a `$ ` command line")
                });
                let shown = l.trim();
                if !shown.is_empty() && shown != "..." && shown != "…" {
                    step.expected.push(shown.to_string());
                }
            }
        }
        assert!(
            !commands.is_empty(),
            "{name}:{}: a console block without a `$ ` command",
            i + 1
        );
        if not_run.is_none() {
            for c in &commands {
                assert!(
                    is_reckon_command(&c.command),
                    "{name}:{}: a command the test runs must be a `reckon` command \
                     (else mark the block `not-run: REASON`): {}",
                    c.line,
                    c.command
                );
            }
        }
        blocks.push(Block::Console {
            line: i + 1,
            commands,
            exit,
            real_data,
            not_run,
        });
    }
    blocks
}

/// Whether `command` runs `reckon`, after any `NAME=value` environment settings.
fn is_reckon_command(command: &str) -> bool {
    let mut rest = command;
    loop {
        let Some((word, tail)) = rest.split_once(' ') else {
            return false;
        };
        if word == "reckon" {
            return true;
        }
        let is_assignment = word.split_once('=').is_some_and(|(name, _)| {
            !name.is_empty() && name.chars().all(|c| c.is_ascii_uppercase() || c == '_')
        });
        if !is_assignment {
            return false;
        }
        rest = tail;
    }
}

fn squeeze(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Whether `actual` is the line `shown`, where `...`/`…` in `shown` stands for any text.
fn line_matches(shown: &str, actual: &str) -> bool {
    let shown = squeeze(shown).replace('…', "...");
    let actual = squeeze(actual);
    let parts: Vec<&str> = shown.split("...").collect();
    if parts.len() == 1 {
        return shown == actual;
    }
    let mut rest = actual.as_str();
    for (k, part) in parts.iter().enumerate() {
        let part = part.trim();
        if k == 0 {
            let Some(r) = rest.strip_prefix(part) else {
                return false;
            };
            rest = r;
        } else if k == parts.len() - 1 {
            return rest.trim_end().ends_with(part);
        } else {
            let Some(at) = rest.find(part) else {
                return false;
            };
            rest = &rest[at + part.len()..];
        }
    }
    true
}

/// A folder of its own for one document's commands, removed when the test ends.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Runs every block of one document in order; returns how many commands ran.
fn run_document(rel: &str) -> usize {
    let root = repo_root();
    let path = root.join(rel);
    let doc = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{rel}: {e}"));
    let blocks = parse(&doc, rel);
    let dir = std::env::temp_dir().join(format!(
        "reckon-guide-{}-{}",
        rel.replace(['/', '.'], "-"),
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let scratch = Scratch(dir);
    let dir = &scratch.0;
    // The documents' examples read files of the repository (`docs/examples/…`) as a user in
    // its root would.
    std::os::unix::fs::symlink(root.join("docs"), dir.join("docs")).unwrap();
    let data = std::env::var_os("RECKON_TEST_DATA").map(PathBuf::from);
    if let Some(d) = &data {
        std::os::unix::fs::symlink(d, dir.join("data")).unwrap();
    }
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_reckon"));
    let path_var = format!(
        "{}:{}",
        bin.parent().unwrap().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let mut ran = 0;
    for block in blocks {
        match block {
            Block::File { name, text } => {
                let path = dir.join(&name);
                std::fs::create_dir_all(path.parent().unwrap()).unwrap();
                std::fs::write(&path, text).unwrap_or_else(|e| panic!("{name}: {e}"))
            }
            Block::Console {
                line,
                commands,
                exit,
                real_data,
                not_run,
            } => {
                if let Some(reason) = not_run {
                    eprintln!("{rel}:{line}: not run ({reason})");
                    continue;
                }
                if real_data && data.is_none() {
                    eprintln!(
                        "{rel}:{line}: skipped: reads the real data and RECKON_TEST_DATA is unset"
                    );
                    continue;
                }
                for step in commands {
                    let started = std::time::Instant::now();
                    let out = Command::new("sh")
                        .arg("-c")
                        .arg(&step.command)
                        .current_dir(dir)
                        .env("PATH", &path_var)
                        .output()
                        .expect("sh runs");
                    eprintln!(
                        "{rel}:{}: {:.2} s: {}",
                        step.line,
                        started.elapsed().as_secs_f64(),
                        step.command.lines().next().unwrap_or("")
                    );
                    let stdout = String::from_utf8_lossy(&out.stdout);
                    let stderr = String::from_utf8_lossy(&out.stderr);
                    let shown_run = format!(
                        "{rel}:{}: `{}`\n--- stdout\n{stdout}--- stderr\n{stderr}",
                        step.line, step.command
                    );
                    assert_eq!(out.status.code(), Some(exit), "exit status of {shown_run}");
                    let printed: Vec<&str> = stdout.lines().chain(stderr.lines()).collect();
                    for shown in &step.expected {
                        assert!(
                            printed.iter().any(|a| line_matches(shown, a)),
                            "the document shows the line\n    {shown}\nwhich is not in what {shown_run}"
                        );
                    }
                    ran += 1;
                }
            }
        }
    }
    ran
}

/// The guide's chapters and the other documents whose commands the test runs.
const DOCUMENTS: &[&str] = &[
    "README.md",
    "docs/guide/README.md",
    "docs/guide/getting-started.md",
    "docs/guide/recordings.md",
    "docs/guide/filters.md",
    "docs/guide/your-robot.md",
    "docs/guide/studies.md",
    "docs/guide/live-ros2.md",
    "docs/guide/evaluation.md",
    "docs/guide/performance.md",
    "docs/guide/guarantees.md",
];

macro_rules! document_test {
    ($name:ident, $doc:literal) => {
        #[test]
        fn $name() {
            assert!(
                DOCUMENTS.contains(&$doc),
                "{} is missing from DOCUMENTS",
                $doc
            );
            run_document($doc);
        }
    };
}

document_test!(readme_commands_run, "README.md");
document_test!(guide_index_commands_run, "docs/guide/README.md");
document_test!(guide_getting_started_runs, "docs/guide/getting-started.md");
document_test!(guide_recordings_runs, "docs/guide/recordings.md");
document_test!(guide_filters_runs, "docs/guide/filters.md");
document_test!(guide_your_robot_runs, "docs/guide/your-robot.md");
document_test!(guide_studies_runs, "docs/guide/studies.md");
document_test!(guide_live_ros2_runs, "docs/guide/live-ros2.md");
document_test!(guide_evaluation_runs, "docs/guide/evaluation.md");
document_test!(guide_performance_runs, "docs/guide/performance.md");
document_test!(guide_guarantees_runs, "docs/guide/guarantees.md");

#[test]
fn every_guide_chapter_is_run() {
    let dir = repo_root().join("docs/guide");
    let mut found: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".md"))
        .map(|n| format!("docs/guide/{n}"))
        .collect();
    found.sort();
    for f in &found {
        assert!(
            DOCUMENTS.contains(&f.as_str()),
            "{f} has no test: add it to DOCUMENTS and a document_test! line in tests/guide.rs"
        );
    }
    for d in DOCUMENTS {
        assert!(
            repo_root().join(d).is_file(),
            "{d} is listed but does not exist"
        );
    }
}

#[test]
fn the_readme_is_at_most_250_lines() {
    let text = std::fs::read_to_string(repo_root().join("README.md")).unwrap();
    let n = text.lines().count();
    assert!(n <= 250, "README.md has {n} lines; the limit is 250");
}

#[test]
fn the_block_parser_reads_commands_options_and_files() {
    let doc = "intro\n\
        ```console exit=1\n\
        $ reckon fuse a.mcap \\\n    --json\n\
        reckon: error: ...\n\
        ...\n\
        ```\n\
        ```toml file=s.toml\n\
        name = \"x\"\n\
        ```\n\
        ```console not-run: needs a ROS 2 graph\n\
        $ reckon node --sensors wheel\n\
        ```\n\
        ```sh\n\
        cargo build\n\
        ```\n";
    let blocks = parse(doc, "t.md");
    assert_eq!(blocks.len(), 3);
    match &blocks[0] {
        Block::Console {
            line,
            commands,
            exit,
            real_data,
            not_run,
        } => {
            assert_eq!(
                (*line, *exit, *real_data, not_run.is_none()),
                (2, 1, false, true)
            );
            assert_eq!(commands.len(), 1);
            assert_eq!(commands[0].command, "reckon fuse a.mcap \\\n    --json");
            assert_eq!(commands[0].expected, vec!["reckon: error: ...".to_string()]);
        }
        b => panic!("{b:?}"),
    }
    match &blocks[1] {
        Block::File { name, text } => {
            assert_eq!((name.as_str(), text.as_str()), ("s.toml", "name = \"x\"\n"))
        }
        b => panic!("{b:?}"),
    }
    match &blocks[2] {
        Block::Console { not_run, .. } => {
            assert_eq!(not_run.as_deref(), Some("needs a ROS 2 graph"))
        }
        b => panic!("{b:?}"),
    }
}

#[test]
#[should_panic(expected = "must be a `reckon` command")]
fn a_runnable_block_with_another_command_is_refused() {
    parse("```console\n$ rm -rf x\n```\n", "t.md");
}

#[test]
fn reckon_commands_may_set_environment_variables_first() {
    assert!(is_reckon_command("reckon info a.mcap"));
    assert!(is_reckon_command("RECKON_SIMD=scalar reckon bench"));
    assert!(!is_reckon_command("rm -rf x; reckon info"));
    assert!(!is_reckon_command("x=1 reckon info"));
    assert!(!is_reckon_command("reckon"));
}

#[test]
#[should_panic(expected = "must say why")]
fn a_not_run_block_without_a_reason_is_refused() {
    parse("```console not-run:\n$ reckon node\n```\n", "t.md");
}

#[test]
fn shown_lines_match_with_wildcards_and_squeezed_spaces() {
    assert!(line_matches(
        "| wheel | 0.05 (0.07) |",
        "|  wheel |   0.05 (0.07) |"
    ));
    assert!(line_matches(
        "APE ... rmse 0.008119 ...",
        "APE (trans) rmse 0.008119 mean 1"
    ));
    assert!(line_matches(
        "{\"final\":{\"x\":-39.8745,…",
        "{\"final\":{\"x\":-39.8745,\"y\":1}"
    ));
    assert!(!line_matches("rmse 0.008119", "rmse 0.008120"));
    assert!(!line_matches("a ... c", "a b d"));
    assert!(!line_matches("x ...", "y x"));
}
