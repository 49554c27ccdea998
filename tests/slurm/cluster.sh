#!/bin/sh
# A one-node Slurm cluster for tests/slurm.rs (Debian's slurm-wlm and munge; root, no
# systemd), all its state under one scratch folder.
#   cluster.sh start DIR   writes DIR/slurm.conf, starts munged, slurmctld and slurmd, waits
#                          for the node to be idle; prints SLURM_CONF=DIR/slurm.conf
#   cluster.sh stop DIR    stops the three daemons by their pid files
set -eu
cmd=$1
dir=$2
case "$cmd" in
start)
  for b in sbatch slurmctld slurmd munged; do
    command -v "$b" >/dev/null || [ -x "/usr/sbin/$b" ] || { echo "cluster.sh: $b not installed (apt-get install slurm-wlm munge)" >&2; exit 2; }
  done
  mkdir -p "$dir/state" "$dir/spool" "$dir/log" "$dir/munge"
  host=$(hostname -s)
  # munge: a key of its own, its socket under DIR (the default /run/munge socket of another
  # cluster is left alone).
  chown munge "$dir/munge"
  if [ ! -f "$dir/munge/munge.key" ]; then
    dd if=/dev/urandom of="$dir/munge/munge.key" bs=1024 count=1 2>/dev/null
    chown munge "$dir/munge/munge.key"; chmod 400 "$dir/munge/munge.key"
  fi
  mkdir -p /run/munge /var/lib/munge /var/log/munge
  chown munge /run/munge /var/lib/munge /var/log/munge
  su -s /bin/sh munge -c "/usr/sbin/munged --key-file=$dir/munge/munge.key --socket=$dir/munge/socket --pid-file=$dir/munge/munged.pid --log-file=$dir/munge/munged.log --seed-file=$dir/munge/seed"
  cat > "$dir/slurm.conf" <<CONF
ClusterName=skyhose-test
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$dir/munge/socket
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
NodeName=$host CPUs=$(nproc) RealMemory=2000 State=UNKNOWN
PartitionName=main Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
  export SLURM_CONF="$dir/slurm.conf"
  /usr/sbin/slurmctld -f "$SLURM_CONF"
  /usr/sbin/slurmd -f "$SLURM_CONF"
  i=0
  until sinfo -h -o %t 2>/dev/null | grep -q idle; do
    i=$((i + 1))
    if [ $i -gt 60 ]; then echo "cluster.sh: the node did not come up idle" >&2; sinfo >&2 || true; exit 3; fi
    sleep 0.5
  done
  echo "SLURM_CONF=$SLURM_CONF"
  ;;
stop)
  for p in "$dir/slurmd.pid" "$dir/slurmctld.pid" "$dir/munge/munged.pid"; do
    [ -f "$p" ] && kill "$(cat "$p")" 2>/dev/null || true
  done
  ;;
*) echo "usage: cluster.sh start|stop DIR" >&2; exit 64 ;;
esac
