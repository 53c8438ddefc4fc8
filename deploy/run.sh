#!/usr/bin/env bash
# Starts the whole process group from a profile.
#
#   deploy/run.sh [PROFILE] [teleop run options...]
#
# PROFILE defaults to deploy/profiles/default.toml (simulated robot,
# surrogate operator, 10 Hz). Builds the release binaries first unless
# TELEOP_SKIP_BUILD=1. Ctrl-C or SIGTERM stops every process cleanly.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

profile="deploy/profiles/default.toml"
if [[ $# -gt 0 && "$1" != --* ]]; then
    profile="$1"
    shift
fi
if [[ ! -f "$profile" ]]; then
    echo "deploy/run.sh: profile not found: $profile" >&2
    exit 2
fi

if [[ "${TELEOP_SKIP_BUILD:-0}" != "1" ]]; then
    echo "deploy/run.sh: building release binaries (first build takes a few minutes)..." >&2
    cargo build --release --bins --quiet
fi

target_dir="${CARGO_TARGET_DIR:-$root/target}"
# exec: the launcher receives Ctrl-C and SIGTERM itself and stops the group.
exec "$target_dir/release/teleop" run --profile "$profile" "$@"
