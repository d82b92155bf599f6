// The `reckon` library's modules, compiled into a target as they are into the library (so the
// targets reach its private modules too; `crate::…` paths inside them resolve to the target's
// root, where these declarations stand). Keep the list equal to the `mod` lines of
// crates/reckon/src/lib.rs.
#[path = "../../crates/reckon/src/advise/mod.rs"]
mod advise;
#[path = "../../crates/reckon/src/cmd/mod.rs"]
mod cmd;
#[path = "../../crates/reckon/src/estimate_file.rs"]
mod estimate_file;
#[path = "../../crates/reckon/src/evaluate.rs"]
mod evaluate;
#[path = "../../crates/reckon/src/fuse.rs"]
mod fuse;
#[path = "../../crates/reckon/src/fusion.rs"]
mod fusion;
#[path = "../../crates/reckon/src/gnss.rs"]
mod gnss;
#[path = "../../crates/reckon/src/gnss_feed.rs"]
mod gnss_feed;
#[path = "../../crates/reckon/src/limits.rs"]
mod limits;
#[path = "../../crates/reckon/src/outputs.rs"]
mod outputs;
#[path = "../../crates/reckon/src/replay.rs"]
mod replay;
#[path = "../../crates/reckon/src/report.rs"]
mod report;
#[path = "../../crates/reckon/src/setup.rs"]
mod setup;
#[path = "../../crates/reckon/src/signals.rs"]
mod signals;
#[path = "../../crates/reckon/src/spill.rs"]
mod spill;
#[path = "../../crates/reckon/src/stdout.rs"]
mod stdout;
#[path = "../../crates/reckon/src/study.rs"]
mod study;
#[path = "../../crates/reckon/src/study_options.rs"]
mod study_options;
#[path = "../../crates/reckon/src/study_recording.rs"]
mod study_recording;
#[path = "../../crates/reckon/src/study_shard.rs"]
mod study_shard;
#[path = "../../crates/reckon/src/truth.rs"]
mod truth;
#[path = "../../crates/reckon/src/tum_behind.rs"]
mod tum_behind;
#[path = "../../crates/reckon/src/tune/mod.rs"]
mod tune;
#[path = "../../crates/reckon/src/twin_check.rs"]
mod twin_check;
