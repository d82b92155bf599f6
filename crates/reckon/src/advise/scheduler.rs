//! `--shard auto`: the slice of a job-array task, read from the scheduler's variables.
//!
//! | scheduler | index | count |
//! |---|---|---|
//! | Slurm job array | (`SLURM_ARRAY_TASK_ID` − `SLURM_ARRAY_TASK_MIN`) / `SLURM_ARRAY_TASK_STEP` | `SLURM_ARRAY_TASK_COUNT` |
//! | Kubernetes Indexed Job | `JOB_COMPLETION_INDEX` | `--shards N` (no variable gives it) |
//! | AWS Batch array job | `AWS_BATCH_JOB_ARRAY_INDEX` | `AWS_BATCH_JOB_ARRAY_SIZE`, else `--shards N` |
//!
//! A missing, unparsable or contradictory variable is an error naming it and its value;
//! variables of two schedulers at once are refused (naming both); `--shards N` that disagrees
//! with the scheduler's count is refused. The caller reads the environment; this module only
//! interprets it (a function from names to values), so it is tested without touching the
//! process's environment.

use super::shard::Shard;
use anyhow::{Result, bail};

/// The slice and a line saying where it came from (for stderr).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AutoShard {
    /// The slice of this task.
    pub shard: Shard,
    /// Which scheduler and variables gave it.
    pub source: String,
}

const SLURM: [&str; 4] = [
    "SLURM_ARRAY_TASK_ID",
    "SLURM_ARRAY_TASK_COUNT",
    "SLURM_ARRAY_TASK_MIN",
    "SLURM_ARRAY_TASK_STEP",
];
const K8S: &str = "JOB_COMPLETION_INDEX";
const AWS: [&str; 2] = ["AWS_BATCH_JOB_ARRAY_INDEX", "AWS_BATCH_JOB_ARRAY_SIZE"];

/// A whole number from variable `name`.
fn number(name: &str, value: &str) -> Result<usize> {
    match value.trim().parse::<usize>() {
        Ok(v) => Ok(v),
        Err(_) => bail!("--shard auto: {name}={value:?} is not a whole number ≥ 0"),
    }
}

/// The count, checked against `--shards` and the limits.
fn count_of(n: usize, from: &str, shards: Option<usize>) -> Result<usize> {
    if let Some(s) = shards
        && s != n
    {
        bail!("--shard auto: --shards {s} contradicts {from}={n}");
    }
    if n == 0 {
        bail!("--shard auto: {from}=0: a job array has at least one task");
    }
    reckon_core::limits::list_len(from, n)?;
    Ok(n)
}

/// The shard of this task, from the scheduler variables `var` gives (`None`: unset).
pub fn detect(var: &dyn Fn(&str) -> Option<String>, shards: Option<usize>) -> Result<AutoShard> {
    let set = |names: &[&str]| -> Vec<String> {
        names
            .iter()
            .filter(|n| var(n).is_some())
            .map(|n| n.to_string())
            .collect()
    };
    let slurm = set(&SLURM[..1]);
    let k8s = set(&[K8S]);
    let aws = set(&AWS[..1]);
    let found: Vec<&String> = slurm.iter().chain(&k8s).chain(&aws).collect();
    if found.len() > 1 {
        bail!(
            "--shard auto: variables of more than one scheduler are set ({}): unset the ones \
             this job does not run under",
            found
                .iter()
                .map(|n| format!("{n}={}", var(n).unwrap_or_default()))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let need = |name: &str| -> Result<String> {
        var(name).ok_or_else(|| anyhow::anyhow!("--shard auto: {name} is not set"))
    };
    if !slurm.is_empty() {
        let id = number(SLURM[0], &need(SLURM[0])?)?;
        let n = number(
            SLURM[1],
            &need(SLURM[1])
                .map_err(|e| e.context("a Slurm job array (sbatch --array=A-B) sets it"))?,
        )?;
        let min = number(SLURM[2], &need(SLURM[2])?)?;
        let step = match var(SLURM[3]) {
            Some(s) => number(SLURM[3], &s)?,
            None => 1,
        };
        if step == 0 {
            bail!("--shard auto: {}=0 is not a step", SLURM[3]);
        }
        let n = count_of(n, SLURM[1], shards)?;
        if id < min || (id - min) % step != 0 || (id - min) / step >= n {
            bail!(
                "--shard auto: {}={id} is not one of the {n} tasks {min}, {}, … (step {step}) that \
                 {}={min}, {}={step} and {}={n} describe: give the array as a range \
                 (sbatch --array=A-B or A-B:S), not a list",
                SLURM[0],
                min + step,
                SLURM[2],
                SLURM[3],
                SLURM[1]
            );
        }
        let index = (id - min) / step;
        return Ok(AutoShard {
            shard: Shard { index, count: n },
            source: format!(
                "Slurm job array: task {id} of {n} ({}={min}, {}={step}) → shard {index}/{n}",
                SLURM[2], SLURM[3]
            ),
        });
    }
    if !k8s.is_empty() {
        let index = number(K8S, &need(K8S)?)?;
        let Some(n) = shards else {
            bail!(
                "--shard auto: {K8S}={index} (a Kubernetes Indexed Job) does not say how many \
                 indexes there are: give --shards N (the Job's completions)"
            );
        };
        let n = count_of(n, "--shards", None)?;
        if index >= n {
            bail!("--shard auto: {K8S}={index} is not below --shards {n}");
        }
        return Ok(AutoShard {
            shard: Shard { index, count: n },
            source: format!(
                "Kubernetes Indexed Job: {K8S}={index}, --shards {n} → shard {index}/{n}"
            ),
        });
    }
    if !aws.is_empty() {
        let index = number(AWS[0], &need(AWS[0])?)?;
        let (n, from) = match var(AWS[1]) {
            Some(s) => (count_of(number(AWS[1], &s)?, AWS[1], shards)?, AWS[1]),
            None => match shards {
                Some(n) => (count_of(n, "--shards", None)?, "--shards"),
                None => bail!(
                    "--shard auto: {}={index} is set but {} is not: set it to the array size, or \
                     give --shards N",
                    AWS[0],
                    AWS[1]
                ),
            },
        };
        if index >= n {
            bail!("--shard auto: {}={index} is not below {from} {n}", AWS[0]);
        }
        return Ok(AutoShard {
            shard: Shard { index, count: n },
            source: format!(
                "AWS Batch array job: {}={index}, {from} {n} → shard {index}/{n}",
                AWS[0]
            ),
        });
    }
    bail!(
        "--shard auto: no job-array variables are set (looked for {} of Slurm, {K8S} of a \
         Kubernetes Indexed Job, {} of AWS Batch); outside a job array give --shard K/N",
        SLURM[0],
        AWS[0]
    )
}

/// `-o` with `{index}` and `{count}` replaced by the shard's (so one command line serves every
/// task of an array).
pub fn output_for(path: &std::path::Path, shard: Shard) -> std::path::PathBuf {
    let text = path.to_string_lossy();
    if !text.contains("{index}") && !text.contains("{count}") {
        return path.to_path_buf();
    }
    text.replace("{index}", &shard.index.to_string())
        .replace("{count}", &shard.count.to_string())
        .into()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn env(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let m: HashMap<String, String> = pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |k| m.get(k).cloned()
    }

    fn slurm(id: &str, count: &str, min: &str, step: &str) -> Vec<(&'static str, String)> {
        vec![
            ("SLURM_ARRAY_TASK_ID", id.into()),
            ("SLURM_ARRAY_TASK_COUNT", count.into()),
            ("SLURM_ARRAY_TASK_MIN", min.into()),
            ("SLURM_ARRAY_TASK_STEP", step.into()),
        ]
    }

    fn detect_in(pairs: &[(&str, String)], shards: Option<usize>) -> Result<AutoShard> {
        let p: Vec<(&str, &str)> = pairs.iter().map(|(k, v)| (*k, v.as_str())).collect();
        detect(&env(&p), shards)
    }

    #[test]
    fn issue33_slurm_range_with_min_and_step_maps_to_consecutive_shards() {
        // --array=1-13:4 → tasks 1, 5, 9, 13 → shards 0..3 of 4
        for (id, want) in [("1", 0), ("5", 1), ("9", 2), ("13", 3)] {
            let a = detect_in(&slurm(id, "4", "1", "4"), None).unwrap();
            assert_eq!(
                a.shard,
                Shard {
                    index: want,
                    count: 4
                }
            );
            assert!(a.source.starts_with("Slurm job array"), "{}", a.source);
        }
        // a list (--array=1,3,8: COUNT 3, MIN 1, STEP 1) is refused, naming the variables
        let e = detect_in(&slurm("8", "3", "1", "1"), None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("SLURM_ARRAY_TASK_ID=8") && e.contains("SLURM_ARRAY_TASK_COUNT=3"),
            "{e}"
        );
        let e = detect_in(&slurm("6", "4", "1", "4"), None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("SLURM_ARRAY_TASK_ID=6"), "{e}");
        let e = detect_in(&slurm("2", "4", "0", "1"), Some(8))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("--shards 8 contradicts SLURM_ARRAY_TASK_COUNT=4"),
            "{e}"
        );
        let e = detect_in(&slurm("x", "4", "0", "1"), None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("SLURM_ARRAY_TASK_ID=\"x\""), "{e}");
        let mut no_count = slurm("2", "4", "0", "1");
        no_count.remove(1);
        let e = format!("{:#}", detect_in(&no_count, None).unwrap_err());
        assert!(e.contains("SLURM_ARRAY_TASK_COUNT is not set"), "{e}");
    }

    #[test]
    fn issue33_kubernetes_needs_shards_and_aws_takes_size_or_shards() {
        let k = |i: &str| vec![("JOB_COMPLETION_INDEX", i.to_string())];
        assert_eq!(
            detect_in(&k("3"), Some(4)).unwrap().shard,
            Shard { index: 3, count: 4 }
        );
        let e = detect_in(&k("3"), None).unwrap_err().to_string();
        assert!(
            e.contains("JOB_COMPLETION_INDEX=3") && e.contains("--shards N"),
            "{e}"
        );
        assert!(
            detect_in(&k("4"), Some(4))
                .unwrap_err()
                .to_string()
                .contains("not below")
        );
        let a = |i: &str, n: Option<&str>| {
            let mut v = vec![("AWS_BATCH_JOB_ARRAY_INDEX", i.to_string())];
            if let Some(n) = n {
                v.push(("AWS_BATCH_JOB_ARRAY_SIZE", n.to_string()));
            }
            v
        };
        assert_eq!(
            detect_in(&a("2", Some("4")), None).unwrap().shard,
            Shard { index: 2, count: 4 }
        );
        assert_eq!(
            detect_in(&a("2", None), Some(4)).unwrap().shard,
            Shard { index: 2, count: 4 }
        );
        let e = detect_in(&a("2", None), None).unwrap_err().to_string();
        assert!(e.contains("AWS_BATCH_JOB_ARRAY_SIZE is not"), "{e}");
        let e = detect_in(&a("2", Some("4")), Some(5))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("--shards 5 contradicts AWS_BATCH_JOB_ARRAY_SIZE=4"),
            "{e}"
        );
    }

    #[test]
    fn issue33_two_schedulers_or_none_are_refused_naming_the_variables() {
        let mut both = slurm("0", "4", "0", "1");
        both.push(("JOB_COMPLETION_INDEX", "1".into()));
        let e = detect_in(&both, Some(4)).unwrap_err().to_string();
        assert!(
            e.contains("SLURM_ARRAY_TASK_ID=0") && e.contains("JOB_COMPLETION_INDEX=1"),
            "{e}"
        );
        let e = detect_in(&[], None).unwrap_err().to_string();
        assert!(
            e.contains("no job-array variables") && e.contains("--shard K/N"),
            "{e}"
        );
    }

    #[test]
    fn issue33_output_placeholders() {
        let s = Shard { index: 2, count: 4 };
        assert_eq!(
            output_for(std::path::Path::new("parts/p-{index}-of-{count}.json"), s),
            std::path::PathBuf::from("parts/p-2-of-4.json")
        );
        assert_eq!(
            output_for(std::path::Path::new("p.json"), s),
            std::path::PathBuf::from("p.json")
        );
    }
}
