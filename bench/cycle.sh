#!/usr/bin/env bash
# The 1 kHz EtherCAT cycle (`ravs bench cycle`: SOEM against the mock drives on a veth in a
# network namespace) next to cyclictest at the same priority and CPU, in the same run: idle
# with the mock sleeping in its socket, idle with it spinning (as an ESC answers in hardware),
# and with the vision pipeline loading the other core. Writes the "cycle" section of
# bench/RESULTS.md. Needs root (namespaces, raw sockets, SCHED_FIFO).
#   bench/cycle.sh [SECONDS]    (default 30 per run; the issue's 60 s: bench/cycle.sh 60)
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-30}
prio=80
cpu=1
if ! command -v cyclictest >/dev/null; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq rt-tests
fi
cargo build --release -q -p ravs -p ravs-mock-slave
ravs=target/release/ravs
out=$(mktemp -d)
load_pid=
cleanup() {
    [ -n "$load_pid" ] && kill "$load_pid" 2>/dev/null || true
    $ravs bus down --name bench >/dev/null 2>&1 || true
}
trap cleanup EXIT

cycle() { # NAME [bus up args...]
    local name=$1
    shift
    $ravs bus down --name bench >/dev/null 2>&1 || true
    $ravs bus up --name bench "$@" >/dev/null
    $ravs bench cycle --interface ravs-bench0 --seconds "$secs" --priority $prio --cpu $cpu --json >"$out/$name.json"
    $ravs bus down --name bench >/dev/null
}
floor() { # NAME
    cyclictest -m -p $prio -i 1000 -a $cpu -t 1 -D "${secs}s" -q -h 20000 >"$out/$1.cyclictest"
}

floor idle-floor
cycle idle
cycle busy --busy-poll
# The vision pipeline at 4096x2160 on one thread, pinned to the other core.
taskset -c 0 $ravs bench vision --size 4096x2160 --threads 1 --frames 1000000 >/dev/null 2>&1 &
load_pid=$!
floor loaded-floor
cycle loaded
kill $load_pid && wait $load_pid 2>/dev/null || true
load_pid=
python3 bench/report.py cycle "bench/cycle.sh $secs" "$out"
