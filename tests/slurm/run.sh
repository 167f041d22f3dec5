#!/bin/bash
# The cluster path against a real Slurm (run by .ci/run as root): start munged, slurmctld and
# slurmd for this one machine, submit an emitted ensemble and an emitted sweep with sbatch,
# wait, collect, compare each with the same work run locally (bit for bit), and stop the
# daemons started here.
# Needs: slurm-wlm and munge (Debian), the release `bench` binary.
set -euo pipefail
BENCH=${BENCH:-$(cd "$(dirname "$0")/../.." && pwd)/target/release/bench}
WORK=$(mktemp -d /tmp/shakebench-slurm.XXXXXX)
HOST=$(hostname -s)
CPUS=$(nproc)
started=()
own_munge=0
own_slurm=0
cleanup() {
  scontrol shutdown >/dev/null 2>&1 || true
  sleep 1
  for p in "${started[@]}"; do kill "$p" >/dev/null 2>&1 || true; done
  if [ "$own_slurm" = 1 ]; then
    pkill -x slurmctld >/dev/null 2>&1 || true
    pkill -x slurmd >/dev/null 2>&1 || true
    sleep 1
    pkill -9 -x slurmctld >/dev/null 2>&1 || true
    pkill -9 -x slurmd >/dev/null 2>&1 || true
  fi
  if [ "$own_munge" = 1 ]; then pkill -x munged >/dev/null 2>&1 || true; fi
}
trap cleanup EXIT

# munge: a key, then the daemon.
mkdir -p /etc/munge /var/log/munge /var/lib/munge /run/munge
if [ ! -s /etc/munge/munge.key ]; then
  dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key status=none
fi
chown -R munge:munge /etc/munge /var/log/munge /var/lib/munge /run/munge 2>/dev/null || true
chmod 0400 /etc/munge/munge.key
munge_ok() { munge -n 2>/dev/null | unmunge >/dev/null 2>&1; }
if ! munge_ok; then
  rm -f /run/munge/munged.pid /run/munge/munge.socket.2 /run/munge/munge.socket.2.lock
  runuser -u munge -- /usr/sbin/munged
  own_munge=1
  for _ in $(seq 1 20); do [ -S /run/munge/munge.socket.2 ] && break; sleep 0.5; done
fi
for i in $(seq 1 20); do
  if munge_ok; then break; fi
  [ "$i" = 20 ] && { echo "munged does not answer" >&2; exit 1; }
  sleep 0.5
done

# One node, one partition, root as the Slurm user.
CONF_DIR=/etc/slurm
mkdir -p "$CONF_DIR" /var/spool/slurmctld /var/spool/slurmd /var/log/slurm
cat > "$CONF_DIR/slurm.conf" <<CONF
ClusterName=shakebench
SlurmctldHost=$HOST
SlurmUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
NodeName=$HOST CPUs=$CPUS State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
if scontrol ping 2>/dev/null | grep -q UP; then
  echo "a slurmctld or slurmd is already running here; stop it first" >&2
  exit 1
fi
own_slurm=1
/usr/sbin/slurmctld -i
sleep 1
started+=("$(cat /run/slurmctld.pid)")
/usr/sbin/slurmd
sleep 1
started+=("$(cat /run/slurmd.pid)")
for _ in $(seq 1 30); do
  if sinfo -h -o '%T' 2>/dev/null | grep -qE 'idle|mixed'; then break; fi
  sleep 1
done
sinfo

ARGS=(ensemble kobe --specimen 3story --duration 5 --vary bulk_modulus_pa=±30%
      --vary base_stiffness_n_per_m=±30% --samples 4 --seed 3 --no-cache)
export SHAKEBENCH_NO_CACHE=1
"$BENCH" "${ARGS[@]}" --emit slurm "$WORK/cluster"
sbatch --wait "$WORK/cluster/ensemble.sbatch"
"$BENCH" collect "$WORK/cluster"
"$BENCH" "${ARGS[@]}" --out "$WORK/local" --threads 2
for f in summary.csv summary.md summary.json; do
  cmp "$WORK/local/$f" "$WORK/cluster/$f"
done
echo "slurm: the collected ensemble equals the local one, bit for bit"
SWEEP=(sweep --records synthetic --controllers attc,pid --specimens bare,1story --seeds 2
       --duration 3 --no-cache)
"$BENCH" "${SWEEP[@]}" --emit slurm "$WORK/sweep-cluster"
sbatch --wait "$WORK/sweep-cluster/sweep.sbatch"
"$BENCH" collect "$WORK/sweep-cluster"
"$BENCH" "${SWEEP[@]}" --out "$WORK/sweep-local"
for f in summary.csv summary.md; do
  cmp "$WORK/sweep-local/$f" "$WORK/sweep-cluster/$f"
done
echo "slurm: the collected sweep equals the local one, bit for bit"
rm -rf "$WORK"
