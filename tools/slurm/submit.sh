#!/usr/bin/env bash
# Submit a pipeline script as a Slurm job of its own, print its job id and exit: the driver job
# runs the script, whose launcher submits each stage's array and waits for it, so no login shell
# has to stay up. The environment goes with it (PARTITION, ACCOUNT, SEEDS, EXP, LAUNCH, ...).
#   PARTITION=cpu ACCOUNT=myproj bash tools/slurm/submit.sh experiments/paper_mt10.sh
# DRIVER_TIME (default 7-00:00:00) is the driver's own time limit; if it ends first, submit again:
# every stage skips what is recorded and the runs it left queued resume (docs/cluster.md). The
# driver's log is outputs/slurm/driver-<job>.log, its exit code outputs/slurm/driver-<job>.rc.
set -euo pipefail
script=$(realpath -e "${1:?usage: submit.sh SCRIPT (e.g. experiments/paper_mt10.sh)}" 2>/dev/null) ||
  { echo "error: no such script: $1" >&2; exit 2; }
cd "$(dirname "$0")/../.."
command -v sbatch >/dev/null || { echo "error: sbatch not found: run this where Slurm's commands are" >&2; exit 2; }
mkdir -p outputs/slurm
sbatch --parsable --job-name=skill-builder-driver --cpus-per-task=1 --mem=2G \
  --time="${DRIVER_TIME:-7-00:00:00}" ${PARTITION:+--partition=$PARTITION} ${ACCOUNT:+--account=$ACCOUNT} \
  --output="$PWD/outputs/slurm/driver-%j.log" --export=ALL --chdir="$PWD" \
  --wrap="bash $(printf %q "$script"); echo \$? > $(printf %q "$PWD")/outputs/slurm/driver-\$SLURM_JOB_ID.rc" | cut -d';' -f1
