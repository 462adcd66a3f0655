#!/usr/bin/env bash
# Bring up a one-node SLURM cluster on 127.0.0.1 (as root): munged, slurmctld, slurmd.
# Debian packages slurmctld slurmd slurm-client munge are installed if missing. State, logs and
# PID files go to $G2P_SLURM_STATE (default /var/tmp/g2p-slurm); stop it with down.sh.
# Fails loudly (non-zero, with the daemons' logs) if the node is not idle within a minute.
# G2P_SLURM_ACCOUNTING=1 adds an accounting database: Debian's slurmdbd mariadb-server (installed
# if missing), a fresh MariaDB on a Unix socket only (no TCP) and slurmdbd on 127.0.0.1, both
# started before slurmctld; slurm.conf then stores accounting there and the cluster is registered.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
state=${G2P_SLURM_STATE:-/var/tmp/g2p-slurm}
conf=/etc/slurm/slurm.conf
host=$(hostname -s)
die() { echo "slurm up.sh: $*" >&2; exit 1; }
case ${G2P_SLURM_ACCOUNTING:-0} in
    0 | "") acct=0 ;;
    1) acct=1 ;;
    *) die "G2P_SLURM_ACCOUNTING must be 1 (accounting database) or 0/unset (none), not '$G2P_SLURM_ACCOUNTING'" ;;
esac
dbdconf=/etc/slurm/slurmdbd.conf
db=$state/mariadb                  # MariaDB's data, PID file and log (owned by user mysql)
dbsock=/run/mysqld/mysqld.sock     # the client library's default socket: slurmdbd finds it there

[ "$(id -u)" = 0 ] || die "needs root (it installs packages and starts daemons); without root deselect the test: pytest -m 'not slurm'"
# Every name used must resolve from /etc/hosts: a miss would fall through to DNS, off this machine.
grep -Eq "^127\.0\.0\.1[[:space:]].*\b${host}\b" /etc/hosts || die "hostname '$host' is not mapped to 127.0.0.1 in /etc/hosts"

# slurm.conf first: without it any Slurm command looks for the controller in DNS SRV records.
if [ -e "$conf" ] && ! head -1 "$conf" | grep -q '^# g2p one-node test cluster'; then
    die "$conf exists and was not written by this script; refusing to overwrite it"
fi
if [ "$acct" = 1 ] && [ -e "$dbdconf" ] && ! head -1 "$dbdconf" | grep -q '^# g2p one-node test cluster'; then
    die "$dbdconf exists and was not written by this script; refusing to overwrite it"
fi
for f in "$state/slurmctld.pid" "$state/slurmd.pid" "$state/slurmdbd.pid" "$db/mariadb.pid"; do
    if [ -s "$f" ] && kill -0 "$(cat "$f")" 2>/dev/null; then die "already running ($f); stop it with down.sh first"; fi
done

rm -rf "$state/ctld" "$state/d"  # a fresh cluster: no jobs recovered from an earlier one
mkdir -p /etc/slurm "$state/ctld" "$state/d"
mem_mb=$(( $(awk '/^MemTotal:/ {print $2}' /proc/meminfo) / 1024 * 9 / 10 ))
sed -e "s|@HOST@|$host|g" -e "s|@STATE@|$state|g" -e "s|@CPUS@|$(nproc)|" -e "s|@MEM_MB@|$mem_mb|" \
    "$here/slurm.conf.in" > "$conf"
if [ "$acct" = 1 ]; then
    # Only in this mode: job records go to slurmdbd on 127.0.0.1 (no job gathering, no cgroups).
    sed -i -e '2s|no accounting database\.$|accounting in slurmdbd on 127.0.0.1 (G2P_SLURM_ACCOUNTING=1).|' \
        -e 's|^AccountingStorageType=accounting_storage/none$|AccountingStorageType=accounting_storage/slurmdbd\nAccountingStorageHost=127.0.0.1\nAccountingStoragePort=6819|' \
        "$conf"
    grep -qx 'AccountingStorageType=accounting_storage/slurmdbd' "$conf" \
        || die "could not switch $conf to accounting_storage/slurmdbd (has slurm.conf.in changed?)"
fi

pkgs=(slurmctld slurmd slurm-client munge)
if ! dpkg -s "${pkgs[@]}" >/dev/null 2>&1; then
    log="$state/apt.log"
    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${pkgs[@]}"; } \
        >"$log" 2>&1 || { cat "$log" >&2; die "apt-get install ${pkgs[*]} failed"; }
fi
if [ "$acct" = 1 ]; then
    apkgs=(slurmdbd mariadb-server)
    if ! dpkg -s "${apkgs[@]}" >/dev/null 2>&1; then
        # Packages must not start their services (a MariaDB or slurmdbd this script does not track):
        # a policy-rc.d that denies every start, for the install only, where there is none already.
        policy=/usr/sbin/policy-rc.d
        if [ ! -e "$policy" ]; then
            printf '#!/bin/sh\n# g2p .ci/slurm/up.sh: no service starts while it installs packages\nexit 101\n' > "$policy"
            chmod 0755 "$policy"
            trap 'rm -f "$policy"' EXIT
        fi
        log="$state/apt-accounting.log"
        { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${apkgs[@]}"; } \
            >"$log" 2>&1 || { cat "$log" >&2; die "apt-get install ${apkgs[*]} failed"; }
        if [ "$(trap -p EXIT)" ]; then rm -f "$policy"; trap - EXIT; fi
    fi
fi

# munged: the key, its directories, run as user munge (it refuses to run as root).
[ -s /etc/munge/munge.key ] || mungekey --create --keyfile=/etc/munge/munge.key
chown munge:munge /etc/munge/munge.key && chmod 0400 /etc/munge/munge.key
install -d -o munge -g munge -m 0755 /run/munge
install -d -o munge -g munge -m 0700 /var/lib/munge /var/log/munge
if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
    runuser -u munge -- munged --pid-file=/run/munge/g2p-munged.pid
fi

logs=("$state/slurmctld.log" "$state/slurmd.log")
if [ "$acct" = 1 ]; then
    logs+=("$state/slurmdbd.log")
    # MariaDB: a fresh data directory each time (like the controller's state), no TCP at all
    # (skip-networking), its own options only (--no-defaults), run as user mysql.
    mdb=(--no-defaults --user=mysql --datadir="$db/data")
    if [ -S "$dbsock" ] && mariadb-admin --no-defaults --socket="$dbsock" ping >/dev/null 2>&1; then
        die "a MariaDB not started by this script answers on $dbsock; stop it first"
    fi
    rm -rf "$db"
    install -d -o mysql -g mysql -m 0700 "$db"
    install -d -o mysql -g mysql -m 0755 /run/mysqld
    mariadb-install-db "${mdb[@]}" --auth-root-authentication-method=socket --skip-test-db \
        >"$db/install.log" 2>&1 || { cat "$db/install.log" >&2; die "mariadb-install-db failed"; }
    setsid mariadbd "${mdb[@]}" --skip-networking --socket="$dbsock" --pid-file="$db/mariadb.pid" \
        --log-error="$db/mariadb.log" --innodb-buffer-pool-size=512M --innodb-lock-wait-timeout=900 \
        </dev/null >>"$db/mariadb.out" 2>&1 &  # slurmdbd logs an error below these two
    mpid=$!
    for _ in $(seq 60); do
        mariadb-admin --no-defaults --socket="$dbsock" ping >/dev/null 2>&1 && break
        kill -0 "$mpid" 2>/dev/null || break
        sleep 1
    done
    if ! mariadb-admin --no-defaults --socket="$dbsock" ping >/dev/null 2>&1; then
        tail -n 30 "$db/mariadb.log" "$db/mariadb.out" >&2 || true
        die "MariaDB did not answer on $dbsock within 60 s"
    fi
    # slurm_acct_db and its user (MariaDB's root logs in by the Unix socket as OS root, no password).
    pass=$(od -An -N16 -tx1 /dev/urandom | tr -d ' \n')
    mariadb --no-defaults --socket="$dbsock" -u root <<SQL || die "could not create slurm_acct_db or its user"
CREATE DATABASE slurm_acct_db;
CREATE USER 'slurm'@'localhost' IDENTIFIED BY '$pass';
GRANT ALL ON slurm_acct_db.* TO 'slurm'@'localhost';
SQL
    slurm_user=$(sed -n 's/^SlurmUser=//p' "$conf")
    [ -n "$slurm_user" ] || die "no SlurmUser in $conf"
    (umask 077; sed -e "s|@STATE@|$state|g" -e "s|@SLURM_USER@|$slurm_user|" -e "s|@DB_PASS@|$pass|" \
        "$here/slurmdbd.conf.in" > "$dbdconf")
    chown "$slurm_user:" "$dbdconf" && chmod 0600 "$dbdconf"
    # slurmdbd before slurmctld, and the cluster registered before the controller reports to it.
    slurmdbd   # daemonises and writes its PID file (see slurmdbd.conf)
    for _ in $(seq 60); do
        sacctmgr -n -P list cluster format=Cluster >/dev/null 2>&1 && break
        sleep 1
    done
    if ! sacctmgr -n -P list cluster format=Cluster >/dev/null 2>&1; then
        tail -n 30 "$state/slurmdbd.log" "$db/mariadb.log" >&2 || true
        die "slurmdbd did not answer within 60 s"
    fi
    # Its port on 127.0.0.1 only (CommunicationParameters=NoInAddrAny in slurmdbd.conf), never 0.0.0.0.
    if command -v ss >/dev/null && ss -Hltn 'sport = :6819' | awk '$4 !~ /^127\.0\.0\.1:/ {bad=1} END {exit !bad}'; then
        ss -ltnp 'sport = :6819' >&2; die "slurmdbd listens on more than 127.0.0.1:6819"
    fi
    cluster=$(sed -n 's/^ClusterName=//p' "$conf")
    [ -n "$cluster" ] || die "no ClusterName in $conf"
    out=$(sacctmgr -i add cluster "$cluster" 2>&1) || { echo "$out" >&2; die "sacctmgr add cluster $cluster failed"; }
fi

slurmctld -f "$conf"   # both daemonise and write their PID files (see slurm.conf)
slurmd -f "$conf"

# With accounting, up also means the controller has registered with slurmdbd (its host is known).
registered() {
    [ "$acct" = 0 ] || [ -n "$(sacctmgr -n -P list cluster "$cluster" format=ControlHost 2>/dev/null)" ]
}
for _ in $(seq 60); do
    if [ "$(sinfo -h -N -o %T 2>/dev/null | sort -u)" = idle ] && registered; then exit 0; fi
    sleep 1
done
tail -n 30 "${logs[@]}" >&2 || true
sinfo -N >&2 || true
die "node $host did not become idle within 60 s"
