#!/bin/bash
# One shard of `reckon advise` per task of a Slurm job array. Submit it, then the merge once
# every task has succeeded:
#
#   jid=$(sbatch --parsable docs/cluster/slurm.sbatch)
#   sbatch --dependency=afterok:$jid --wrap 'reckon merge advise-parts/part-*.json --json > answer.json'
#
# `--shard auto` reads SLURM_ARRAY_TASK_ID/_MIN/_STEP/_COUNT (any range --array=A-B[:S] works)
# and names the shard on stderr; `{index}` in -o becomes the shard's index. The answer does not
# depend on the number of tasks, and a task that is retried rewrites its part file whole.
# Change the search with REQUIRE and ADVISE_ARGS (exported to the tasks by sbatch).
# A study splits the same way (its seeds k with k mod N = K per task): make the last line
#   "$RECKON" study --scenario NAME --seeds 1000 --shard auto -o "$PARTS/part-{index}.json"
#SBATCH --job-name=reckon-advise
#SBATCH --array=0-3
#SBATCH --cpus-per-task=4
#SBATCH --time=04:00:00
#SBATCH --output=reckon-advise-%A_%a.log
set -euo pipefail
RECKON="${RECKON:-reckon}"
PARTS="${PARTS:-advise-parts}"
REQUIRE="${REQUIRE:-p95 drift at 60 s <= 5 m}"
mkdir -p "$PARTS"
# shellcheck disable=SC2086 # ADVISE_ARGS is a list of flags
"$RECKON" advise --require "$REQUIRE" ${ADVISE_ARGS:-} --shard auto -o "$PARTS/part-{index}.json"
