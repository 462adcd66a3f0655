#!/usr/bin/env bash
# Stop what up.sh started, by PID: slurmd, slurmctld, then (accounting mode) slurmdbd and MariaDB,
# then munged (if up.sh started it). Each is stopped only if its PID file names a live process.
# /etc/slurm/slurm.conf stays, so a later Slurm command fails fast instead of querying DNS.
set -uo pipefail
state=${G2P_SLURM_STATE:-/var/tmp/g2p-slurm}
for f in "$state/slurmd.pid" "$state/slurmctld.pid" "$state/slurmdbd.pid" "$state/mariadb/mariadb.pid" \
         /run/munge/g2p-munged.pid; do
    [ -s "$f" ] || continue
    pid=$(cat "$f")
    kill "$pid" 2>/dev/null || continue
    for _ in $(seq 30); do kill -0 "$pid" 2>/dev/null || break; sleep 0.5; done
    kill -0 "$pid" 2>/dev/null && kill -9 "$pid" 2>/dev/null
    rm -f "$f"
done
exit 0
