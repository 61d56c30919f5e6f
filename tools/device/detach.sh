#!/usr/bin/env bash
# Run work that outlives one device call (run on the GPU machine, from the repo root).
#   detach.sh start NAME CMD...   start CMD in its own process session (setsid), so that it keeps
#                                 running after the device call that started it returns, while
#                                 the machine stays held by the next call; output in
#                                 $DETACH_DIR/NAME.log, exit status in NAME.rc when it ends.
#   detach.sh wait NAME SECONDS   block until NAME ends or SECONDS pass; print the log's tail;
#                                 exit 0 if it ended (with its status in NAME.rc), 124 if not.
#   detach.sh status NAME         "running", "ended rc=N" or "unknown"; exit 0.
# The device tool kills whatever a call leaves running except a new process session, and hands
# an idle machine back after about 30 s: so a chain of calls issued back to back can share one
# long run (no restart, no re-compile, no reload), each call packing what is there so far.
set -uo pipefail
DETACH_DIR=${DETACH_DIR:-/tmp/detach}
mkdir -p "$DETACH_DIR"
cmd=${1:-}; name=${2:-}
[ -n "$cmd" ] && [ -n "$name" ] || { echo "usage: detach.sh start|wait|status NAME ..." >&2; exit 2; }
[[ $name =~ ^[A-Za-z0-9_.-]+$ ]] || { echo "detach.sh: bad name '$name'" >&2; exit 2; }
log=$DETACH_DIR/$name.log; rc=$DETACH_DIR/$name.rc; pidf=$DETACH_DIR/$name.pid
running() { [ -f "$pidf" ] && kill -0 "$(cat "$pidf")" 2>/dev/null && [ ! -f "$rc" ]; }
case $cmd in
  start)
    shift 2
    [ $# -gt 0 ] || { echo "detach.sh start: no command" >&2; exit 2; }
    if running; then echo "detach.sh: $name is already running (pid $(cat "$pidf"))" >&2; exit 1; fi
    rm -f "$rc"
    # The inner shell records the exit status; setsid puts it in a session of its own.
    setsid bash -c '"$@" > "$0.log" 2>&1; echo $? > "$0.rc"' "$DETACH_DIR/$name" "$@" \
      < /dev/null > /dev/null 2>&1 &
    echo $! > "$pidf"
    echo "started $name (pid $(cat "$pidf")), log $log" ;;
  wait)
    secs=${3:?detach.sh wait NAME SECONDS}
    end=$(( $(date +%s) + secs ))
    while running && [ "$(date +%s)" -lt "$end" ]; do sleep 2; done
    [ -f "$log" ] && tail -n "${TAIL_LINES:-20}" "$log"
    if [ -f "$rc" ]; then echo "$name ended rc=$(cat "$rc")"; exit 0; fi
    if running; then echo "$name still running after ${secs} s"; exit 124; fi
    echo "$name: not running and no exit status (killed?)"; exit 1 ;;
  status)
    if [ -f "$rc" ]; then echo "ended rc=$(cat "$rc")"
    elif running; then echo running
    else echo unknown; fi ;;
  *) echo "detach.sh: unknown command '$cmd'" >&2; exit 2 ;;
esac
