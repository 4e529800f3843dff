#!/usr/bin/env bash
# Prepare, on a machine with PyPI access, the wheels that scripts/gpu_check.sh and gpu_train.sh install on a GPU machine
# that has no network (Python 3.12, x86-64). Versions are the ones installed here, so the GPU run tests
# what was tested on the CPU.
#
# The warp-lang wheel alone is ~150 MB, more than one device call may carry (64 MiB with the working
# tree), so the kit is one tar split into parts of PART_SIZE (default 52M): .whl/part1 .. .whl/partN.
# Carry one part per call on the same warm machine (each call must follow the last within its warm time):
#     call i < N:  carry [".whl/part<i>"], command "bash scripts/gpu_check.sh --stash"
#     call N:      carry [".whl/part<N>"], command "bash scripts/gpu_check.sh"
# --stash copies the carried part to /tmp/anybody_whl; the last call joins all parts and runs the checks.
set -euo pipefail
cd "$(dirname "$0")/.."
PART_SIZE="${PART_SIZE:-52M}"

version() { python -c "import importlib.metadata as m; print(m.version('$1'))"; }
pkgs=("mujoco==$(version mujoco)" "mujoco-core==$(version mujoco-core)"
      "mujoco-warp==$(version mujoco-warp)" "warp-lang==$(version warp-lang)")

grep -qxF '/.whl/' .git/info/exclude 2>/dev/null || echo '/.whl/' >>.git/info/exclude
rm -rf .whl && mkdir -p .whl/wheels
python -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
  --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 --platform manylinux_2_17_x86_64 \
  --platform manylinux2014_x86_64 -d .whl/wheels "${pkgs[@]}"
tar -C .whl -cf .whl/kit.tar wheels
(cd .whl && split -b "$PART_SIZE" -d kit.tar kit.tar.part- && sha256sum kit.tar >kit.sha256)
i=0
for part in .whl/kit.tar.part-*; do
  i=$((i + 1))
  mkdir -p ".whl/part$i" && mv "$part" ".whl/part$i/" && cp .whl/kit.sha256 ".whl/part$i/"
done
rm -rf .whl/wheels .whl/kit.tar
echo "wheel kit: ${pkgs[*]}"
echo "$i parts: $(du -sh .whl/part* | awk '{printf "%s=%s ", $2, $1}')"
