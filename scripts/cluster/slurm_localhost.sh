#!/usr/bin/env bash
# A dataset run sharded over a real Slurm cluster of one node (this machine): installs Debian's slurm-wlm and munge
# if needed, writes a localhost slurm.conf, starts munged, slurmctld and slurmd, submits the shards of a bop-infer
# run as an array job (scripts/cluster/bop_infer_array.sbatch), waits for it, merges the shards with
# `gigapose bop-merge` and scores the merge with `gigapose bop-eval`. Run by hand (as root), not in CI:
#
#   bash scripts/cluster/slurm_localhost.sh DATASET DETECTIONS OUT_DIR [SHARDS] [bop-infer options...]
#   bash scripts/cluster/slurm_localhost.sh ../shared/data/lmo-mini lmo_dets.json /tmp/slurm_run 2 --refine 3 --hypotheses 5
#
# A --targets file among the bop-infer options is used by the final bop-eval as well.
# On a real cluster, skip the set-up part: submit bop_infer_array.sbatch with sbatch --array=0-(N-1) and the same
# environment, then run bop-merge on the shard CSVs (docs/CLUSTER.md).
set -euo pipefail
cd "$(dirname "$0")/../.."
REPO=$PWD
DATASET=$(realpath "${1:?dataset}")
DETECTIONS=$(realpath "${2:?detections JSON}")
OUT_DIR=${3:?output folder}
SHARDS=${4:-2}
shift 4 || shift $#
EXTRA_ARGS="$*"
mkdir -p "$OUT_DIR"
OUT_DIR=$(realpath "$OUT_DIR")
BIN=$REPO/build/gigapose
[ -x "$BIN" ] || { echo "build first: bash scripts/build.sh" >&2; exit 1; }

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  echo "[slurm] installing slurm-wlm and munge"
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
fi
CONF_DIR=/etc/slurm
mkdir -p "$CONF_DIR" /var/spool/slurmctld /var/spool/slurmd /var/log/slurm /run/munge
CPUS=$(nproc)
MEM=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 - 1024 ))
cat > "$CONF_DIR/slurm.conf" <<CONF
ClusterName=gigapose-local
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
ReturnToService=2
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
NodeName=localhost CPUs=$CPUS RealMemory=$MEM State=UNKNOWN
PartitionName=local Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
[ -f /etc/munge/munge.key ] || { mkdir -p /etc/munge; dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key 2>/dev/null; }
chown -R munge:munge /etc/munge /run/munge 2>/dev/null || true
chmod 400 /etc/munge/munge.key
pgrep -x munged >/dev/null || su -s /bin/sh munge -c "munged" || munged --force
pgrep -x slurmctld >/dev/null || slurmctld
pgrep -x slurmd >/dev/null || slurmd
for _ in $(seq 30); do sinfo -h -o %T 2>/dev/null | grep -qE 'idle|mix|alloc' && break; sleep 1; done
sinfo
scontrol update nodename=localhost state=resume 2>/dev/null || true

echo "[slurm] submitting $SHARDS shards"
JOB=$(cd "$OUT_DIR" && GIGAPOSE_BIN=$BIN DATASET=$DATASET DETECTIONS=$DETECTIONS OUT_DIR=$OUT_DIR SHARDS=$SHARDS \
      EXTRA_ARGS="$EXTRA_ARGS" OMP_WAIT_POLICY=passive \
      sbatch --parsable --export=ALL --array=0-$((SHARDS - 1)) "$REPO/scripts/cluster/bop_infer_array.sbatch")
echo "[slurm] job $JOB"
while squeue -h -j "$JOB" 2>/dev/null | grep -q .; do sleep 5; done
sacct -j "$JOB" --format=JobID,State,Elapsed,ExitCode 2>/dev/null || true
for I in $(seq 0 $((SHARDS - 1))); do
  [ -f "$OUT_DIR/shard_$I.csv" ] || { echo "[slurm] shard $I wrote no CSV (see $OUT_DIR/*_${JOB}_$I.log)" >&2; exit 1; }
done
SHARD_CSVS=()
for I in $(seq 0 $((SHARDS - 1))); do SHARD_CSVS+=("$OUT_DIR/shard_$I.csv"); done
"$BIN" bop-merge --out "$OUT_DIR/merged.csv" "${SHARD_CSVS[@]}"
# Score the targets the shards ran on: bop-infer's --targets, when given, goes to bop-eval too.
EVAL_ARGS=()
ARGS=($EXTRA_ARGS)
for ((i = 0; i < ${#ARGS[@]}; ++i)); do
  [ "${ARGS[$i]}" = "--targets" ] && [ $((i + 1)) -lt ${#ARGS[@]} ] && EVAL_ARGS=(--targets "${ARGS[$((i + 1))]}")
done
"$BIN" bop-eval --dataset "$DATASET" --results "$OUT_DIR/merged.csv" "${EVAL_ARGS[@]}"
