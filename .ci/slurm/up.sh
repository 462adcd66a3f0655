#!/usr/bin/env bash
# Bring up a one-node SLURM cluster on 127.0.0.1 (as root): munged, slurmctld, slurmd.
# Debian packages slurmctld slurmd slurm-client munge are installed if missing. State, logs and
# PID files go to $G2P_SLURM_STATE (default /var/tmp/g2p-slurm); stop it with down.sh.
# Fails loudly (non-zero, with the daemons' logs) if the node is not idle within a minute.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
state=${G2P_SLURM_STATE:-/var/tmp/g2p-slurm}
conf=/etc/slurm/slurm.conf
host=$(hostname -s)
die() { echo "slurm up.sh: $*" >&2; exit 1; }

[ "$(id -u)" = 0 ] || die "needs root (it installs packages and starts daemons); without root deselect the test: pytest -m 'not slurm'"
# Every name used must resolve from /etc/hosts: a miss would fall through to DNS, off this machine.
grep -Eq "^127\.0\.0\.1[[:space:]].*\b${host}\b" /etc/hosts || die "hostname '$host' is not mapped to 127.0.0.1 in /etc/hosts"

# slurm.conf first: without it any Slurm command looks for the controller in DNS SRV records.
if [ -e "$conf" ] && ! head -1 "$conf" | grep -q '^# g2p one-node test cluster'; then
    die "$conf exists and was not written by this script; refusing to overwrite it"
fi
for f in "$state/slurmctld.pid" "$state/slurmd.pid"; do
    if [ -s "$f" ] && kill -0 "$(cat "$f")" 2>/dev/null; then die "already running ($f); stop it with down.sh first"; fi
done

rm -rf "$state/ctld" "$state/d"  # a fresh cluster: no jobs recovered from an earlier one
mkdir -p /etc/slurm "$state/ctld" "$state/d"
mem_mb=$(( $(awk '/^MemTotal:/ {print $2}' /proc/meminfo) / 1024 * 9 / 10 ))
sed -e "s|@HOST@|$host|g" -e "s|@STATE@|$state|g" -e "s|@CPUS@|$(nproc)|" -e "s|@MEM_MB@|$mem_mb|" \
    "$here/slurm.conf.in" > "$conf"

pkgs=(slurmctld slurmd slurm-client munge)
if ! dpkg -s "${pkgs[@]}" >/dev/null 2>&1; then
    log="$state/apt.log"
    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${pkgs[@]}"; } \
        >"$log" 2>&1 || { cat "$log" >&2; die "apt-get install ${pkgs[*]} failed"; }
fi

# munged: the key, its directories, run as user munge (it refuses to run as root).
[ -s /etc/munge/munge.key ] || mungekey --create --keyfile=/etc/munge/munge.key
chown munge:munge /etc/munge/munge.key && chmod 0400 /etc/munge/munge.key
install -d -o munge -g munge -m 0755 /run/munge
install -d -o munge -g munge -m 0700 /var/lib/munge /var/log/munge
if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
    runuser -u munge -- munged --pid-file=/run/munge/g2p-munged.pid
fi

slurmctld -f "$conf"   # both daemonise and write their PID files (see slurm.conf)
slurmd -f "$conf"

for _ in $(seq 60); do
    if [ "$(sinfo -h -N -o %T 2>/dev/null | sort -u)" = idle ]; then exit 0; fi
    sleep 1
done
tail -n 30 "$state/slurmctld.log" "$state/slurmd.log" >&2 || true
sinfo -N >&2 || true
die "node $host did not become idle within 60 s"
