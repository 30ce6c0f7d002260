#!/usr/bin/env bash
# The 1 kHz EtherCAT cycle (`ravs bench cycle`: SOEM against the mock drives on a veth in a
# network namespace) next to cyclictest at the same priority and CPU, in the same run: idle
# with the mock polling its socket (as hardware answers) and sleeping in it, and with the
# vision pipeline loading the other core (where the mock runs, at a real-time priority).
# Writes the "cycle" section of bench/RESULTS.md. Needs root (namespaces, raw sockets, SCHED_FIFO). This VM's latency comes
# in bursts, so each condition alternates ROUNDS x (cyclictest, cycle) and the report takes
# medians over the rounds.
#   bench/cycle.sh [SECONDS] [ROUNDS]    (default 10 s x 3 rounds per condition)
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-10}
rounds=${2:-3}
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

cycle() { # NAME [ravs bus up args...]
    local name=$1
    shift
    $ravs bus down --name bench >/dev/null 2>&1 || true
    # The mock (the drives' hardware) on the other core.
    $ravs bus up --name bench --cpus 0 "$@" >/dev/null
    $ravs bench cycle --interface ravs-bench0 --seconds "$secs" --priority $prio --cpu $cpu --json >"$out/$name.json"
    $ravs bus down --name bench >/dev/null
}
floor() { # NAME
    cyclictest -m -p $prio -i 1000 -a $cpu -t 1 -D "${secs}s" -q -h 20000 >"$out/$1.cyclictest"
}

for r in $(seq "$rounds"); do
    floor "idle-floor.$r"
    # Spinning, at the normal scheduler: a real-time spinner starves the CPU's softirq thread,
    # which hands it the master's frames (frames lost, measured).
    cycle "idle.$r" --busy-poll --priority 0
    floor "idle-sleeping-floor.$r"
    # Sleeping, at a priority just below the cycle's.
    cycle "idle-sleeping.$r" --priority $((prio - 10))
done
# The vision pipeline at 4096x2160 on one thread, pinned to the other core.
taskset -c 0 $ravs bench vision --size 4096x2160 --threads 1 --frames 1000000 >/dev/null 2>&1 &
load_pid=$!
for r in $(seq "$rounds"); do
    floor "loaded-floor.$r"
    cycle "loaded.$r" --priority $((prio - 10))
done
kill $load_pid && wait $load_pid 2>/dev/null || true
load_pid=
python3 bench/report.py cycle "bench/cycle.sh $secs $rounds" "$out"
