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
# forbid CRATE DEP..: fails naming each DEP that CRATE links (normal edges),
# and fails when cargo tree cannot answer (never a silent pass).
forbid() {
    local crate=$1 tree dep
    shift
    if ! tree=$(cargo tree --locked -p "$crate" -e normal --prefix none 2>&1); then
        echo "architecture: cargo tree fails for $crate: $tree" >&2
        broken=1
        return
    fi
    for dep in "$@"; do
        if grep -q "^$dep v" <<<"$tree"; then
            echo "architecture: $crate links $dep:" >&2
            cargo tree --locked -p "$crate" -e normal -i "$dep" >&2 || true
            broken=1
        fi
    done
}
no_transport=(teleop-clock teleop-driver teleop-operator teleop-ik-blend teleop-assist
    teleop-recorder teleop-console teleop-hardware teleop-emulator teleop-stage-kit teleop-agent
    teleop-train teleop-dataset teleop-lerobot)
for crate in "${no_transport[@]}"; do
    forbid "$crate" iceoryx2
done
forbid teleop-experiment teleop-processes
forbid teleop-driver rapier3d teleop-sim
forbid teleop-hardware rapier3d teleop-sim
python3 tools/module_cycles.py . >&2 || broken=1
[ "$broken" = 0 ] && echo "architecture: ${#no_transport[@]} crates without a transport; the in-process runner without the process loops; the driver's seam and the hardware driver without the simulator; no import circle"
exit "$broken"
