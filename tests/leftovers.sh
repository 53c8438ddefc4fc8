#!/usr/bin/env bash
# What tests left on this machine: processes, shared-memory files in
# /dev/shm and iceoryx2 discovery directories under /tmp/iceoryx2 of a
# test's iceoryx2 prefix, and the two-host tests' network namespaces. Exits 1 and lists them when there are any.
#
#   tests/leftovers.sh            list; exit 1 if anything is left
#   tests/leftovers.sh --remove   also kill the orphaned processes (their
#                                 parent is gone) and remove the files of
#                                 prefixes no live process uses
#
# A process is a test's when it carries a test prefix, or when it runs a
# binary of this checkout's target directory and its parent is gone (a
# test binary that died without stopping what it started). Test prefixes
# are tl_ (the integration tests' runs), tlh_ (two hosts) and tlp followed
# by a letter or _ (unit tests, benches, probes); a user's run is
# tlp<pid>_ and is never listed.
set -uo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
target="${CARGO_TARGET_DIR:-$root/target}"
pattern='^tl(_|h_|p[a-z_])'
remove=0
[ "${1:-}" = "--remove" ] && remove=1

# The iceoryx2 prefix of process $1: its environment's, else its --prefix
# argument (the launcher gets it on the command line).
prefix_of() {
    local p
    p=$(tr '\0' '\n' 2>/dev/null <"/proc/$1/environ" | sed -n 's/^TELEOP_IOX_PREFIX=//p' | head -n 1)
    if [ -z "$p" ]; then
        p=$(tr '\0' '\n' 2>/dev/null <"/proc/$1/cmdline" | sed -n '/^--prefix$/{n;p;q}')
    fi
    echo "$p"
}

found=0
declare -A live=()
orphans=()
for dir in /proc/[0-9]*; do
    pid=${dir#/proc/}
    [ "$pid" = "$$" ] && continue
    prefix=$(prefix_of "$pid")
    ppid=$(awk '/^PPid:/ {print $2}' "$dir/status" 2>/dev/null)
    if ! [[ "$prefix" =~ $pattern ]]; then
        exe=$(readlink "$dir/exe" 2>/dev/null)
        [[ "$ppid" = 1 && "$exe" == "$target"/* ]] || continue
    fi
    cmd=$(tr '\0' ' ' 2>/dev/null <"$dir/cmdline" | cut -c1-160)
    echo "process $pid (parent $ppid, prefix ${prefix:-none}): $cmd"
    found=1
    if [ "$remove" = 1 ] && [ "$ppid" = 1 ]; then
        orphans+=("$pid")
    elif [ -n "$prefix" ]; then
        live[$prefix]=1
    fi
done
if [ "${#orphans[@]}" -gt 0 ]; then
    kill -TERM "${orphans[@]}" 2>/dev/null
    for _ in 1 2 3 4 5 6 7 8 9 10; do
        alive=0
        for pid in "${orphans[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
        [ "$alive" = 0 ] && break
        sleep 0.5
    done
    kill -KILL "${orphans[@]}" 2>/dev/null
    sleep 0.2
fi

shopt -s nullglob
for path in /dev/shm/tl* /tmp/iceoryx2/tl*; do
    name=$(basename "$path")
    [[ "$name" =~ $pattern ]] || continue
    echo "file $path"
    found=1
    if [ "$remove" = 1 ]; then
        in_use=0
        for p in "${!live[@]}"; do
            [[ "$name" == "$p"* ]] && in_use=1
        done
        [ "$in_use" = 0 ] && rm -rf "$path"
    fi
done

# Network namespaces of the two-host tests and bench (tlh_m<pid>_<n>,
# tlh_r<pid>_<n>); with --remove, those whose creating process is gone.
if command -v ip >/dev/null 2>&1; then
    for ns in $(ip netns list 2>/dev/null | awk '{print $1}'); do
        [[ "$ns" =~ ^tlh_[mr]([0-9]+)_ ]] || continue
        echo "network namespace $ns"
        found=1
        owner=${BASH_REMATCH[1]}
        if [ "$remove" = 1 ] && ! kill -0 "$owner" 2>/dev/null; then
            ip netns pids "$ns" 2>/dev/null | xargs -r kill -KILL 2>/dev/null
            ip netns delete "$ns" 2>/dev/null
        fi
    done
fi
exit "$found"
