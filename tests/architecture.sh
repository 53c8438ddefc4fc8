#!/usr/bin/env bash
# The layering rules of the workspace, from what each crate links
# (`cargo tree`, no build): exits 1 naming every rule broken.
#
#   - the stage crates, the agent, training, datasets and LeRobot link no
#     iceoryx2 (a stage holds its logic; its loop is in teleop-processes);
#   - the in-process runner (teleop-experiment) links no process loop
#     (teleop-processes);
#   - the driver's seam (teleop-driver) and the hardware driver
#     (teleop-hardware) link neither rapier nor the simulator (the
#     emulator, teleop-emulator, does);
#   - no import circle between the top-level modules of any crate
#     (tools/module_cycles.py).
#
#   tests/architecture.sh
set -euo pipefail
cd "$(dirname "$0")/.."

broken=0
links() { # crate dependency: whether crate links dependency (normal edges)
    cargo tree --locked -p "$1" -e normal --prefix none 2>/dev/null | grep -q "^$2 v"
}
no_transport=(teleop-clock teleop-driver teleop-operator teleop-ik-blend teleop-assist
    teleop-recorder teleop-console teleop-hardware teleop-emulator teleop-stage-kit teleop-agent
    teleop-train teleop-dataset teleop-lerobot)
for crate in "${no_transport[@]}"; do
    cargo tree --locked -p "$crate" -e normal >/dev/null 2>&1 || { echo "architecture: cargo tree fails for $crate" >&2; broken=1; continue; }
    if links "$crate" iceoryx2; then
        echo "architecture: $crate links iceoryx2:" >&2
        cargo tree --locked -p "$crate" -e normal -i iceoryx2 >&2 || true
        broken=1
    fi
done
if links teleop-experiment teleop-processes; then
    echo "architecture: the in-process runner (teleop-experiment) links the process loops (teleop-processes)" >&2
    broken=1
fi
for crate in teleop-driver teleop-hardware; do
    for sim in rapier3d teleop-sim; do
        if links "$crate" "$sim"; then
            echo "architecture: $crate links $sim:" >&2
            cargo tree --locked -p "$crate" -e normal -i "$sim" >&2 || true
            broken=1
        fi
    done
done
python3 tools/module_cycles.py . >&2 || broken=1
[ "$broken" = 0 ] && echo "architecture: ${#no_transport[@]} crates without a transport; the in-process runner without the process loops; the driver's seam and the hardware driver without the simulator; no import circle"
exit "$broken"
