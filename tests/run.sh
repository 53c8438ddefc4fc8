#!/usr/bin/env bash
# The test command (README, "Quick start"): installs what the tests need
# and a fresh machine lacks, runs every test of the workspace, then checks
# that no test left a process, shared memory or a discovery directory.
#
#   tests/run.sh [cargo test options...]     e.g. tests/run.sh -p teleop-integration-tests
#
# Each step says what it does and how long it took; a step whose tool is
# already there says so and takes no time, so a second run installs
# nothing. What it installs (once per machine):
#   - Debian's chromium, curl and iproute2 (apt-get; root or sudo),
#   - playwright-core from the npm registry into tests/browser/node_modules,
#   - a Python venv in target/py-venv with tests/python/requirements.txt
#     from PyPI,
#   - teleop-link, the two-host link (cargo install --path services/link
#     into ~/.cargo/bin; zenoh, so a few minutes once per machine).
# A step that cannot install its tool stops here with one line saying
# which and why: no test is skipped.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

say() { echo "tests/run.sh: $*" >&2; }
fail() { say "error: $*"; exit 1; }
step_started=0
step() { step_started=$(date +%s); say "$*"; }
done_step() { say "  done in $(($(date +%s) - step_started)) s${1:+: $1}"; }

sudo=""
[ "$(id -u)" = 0 ] || sudo="sudo"
apt_install() {
    # apt-get's lists may be missing on a fresh machine: update once, retry.
    $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -q "$@" >/dev/null \
        || { $sudo apt-get update -q >/dev/null && $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -q "$@" >/dev/null; }
}

# One step: Debian's PACKAGE (which provides COMMAND) for WHAT, unless
# COMMAND is already there.
debian_step() {
    step "Debian's $2 ($3)"
    if command -v "$1" >/dev/null; then
        done_step "already installed"
    else
        apt_install "$2" || fail "could not install Debian's $2 with apt-get"
        done_step "installed"
    fi
}

for tool in cargo python3 npm; do
    command -v "$tool" >/dev/null || fail "$tool is missing (the tests need the Rust toolchain, Python 3 and Node.js's npm)"
done

debian_step chromium chromium "the console's browser tests"
debian_step curl curl "checks the console's TLS certificate"

step "playwright-core (tests/browser, from the npm registry)"
stamp=tests/browser/node_modules/.teleop-lock
if [ -d tests/browser/node_modules/playwright-core ] && cmp -s tests/browser/package-lock.json "$stamp"; then
    done_step "already installed"
else
    npm ci --prefix tests/browser --no-audit --no-fund --loglevel=error \
        || fail "npm ci --prefix tests/browser failed"
    cp tests/browser/package-lock.json "$stamp"
    done_step "installed"
fi

step "Python venv target/py-venv (tests/python/requirements.txt, from PyPI)"
venv=target/py-venv
mkdir -p target
[ -x "$venv/bin/python" ] || python3 -m venv "$venv" || fail "python3 -m venv $venv failed"
if cmp -s tests/python/requirements.txt "$venv/.teleop-requirements"; then
    done_step "already installed"
else
    "$venv/bin/pip" install -q --disable-pip-version-check -r tests/python/requirements.txt \
        || fail "pip could not install tests/python/requirements.txt into $venv"
    cp tests/python/requirements.txt "$venv/.teleop-requirements"
    done_step "installed"
fi

debian_step ip iproute2 "the two-host test's network namespaces"

step "teleop-link (services/link: the two-host link over zenoh, for the two-host test)"
cargo_home="${CARGO_HOME:-$HOME/.cargo}"
cargo_bin="$cargo_home/bin"
# Installed once per machine and per source: the stamp is a hash of the
# link's sources; its build cache is kept beside cargo's, so a change to
# the link rebuilds the link alone.
link_hash=$(cat services/link/Cargo.toml services/link/Cargo.lock services/link/src/*.rs | sha256sum | cut -d' ' -f1)
link_stamp="$cargo_home/teleop-link.sha256"
if [ -x "$cargo_bin/teleop-link" ] && [ "$(cat "$link_stamp" 2>/dev/null)" = "$link_hash" ]; then
    done_step "already installed"
else
    say "  cargo install: about 500 crates (zenoh), 6-10 minutes on 2 cores the first time on a machine"
    cargo install -q --locked --force --path services/link --target-dir "$cargo_home/teleop-link-build" \
        || fail "cargo install --path services/link failed"
    echo "$link_hash" > "$link_stamp"
    done_step "installed into $cargo_bin"
fi

# What runs of tests killed on this machine earlier left (test prefixes
# only: a user's own runs, prefix tlp<pid>_, are not touched).
tests/leftovers.sh --remove >/dev/null || true

step "the workspace's layering (tests/architecture.sh)"
tests/architecture.sh || fail "a crate links what its layer must not (listed above)"
done_step "held"

step "cargo test --release --workspace --locked --no-fail-fast $*"
status=0
cargo test --release --workspace --locked --no-fail-fast "$@" || status=$?
done_step "exit status $status"

step "nothing of a test left behind"
if ! tests/leftovers.sh; then
    tests/leftovers.sh --remove >/dev/null || true
    fail "a test left processes or shared memory behind (listed above; now removed)"
fi
done_step "no process, shared-memory file or discovery directory of a test prefix"
exit "$status"
