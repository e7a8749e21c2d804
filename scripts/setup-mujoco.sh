#!/usr/bin/env bash
# Installs libmujoco 3.17.0 (the version mujoco-rs 7.0.0 needs) into .tools/mujoco-3.17.0/lib
# from PyPI's `mujoco==3.17.0` wheel, with the `libmujoco.so` link mujoco-rs's build looks for.
# Prints the folder (for MUJOCO_DYNAMIC_LINK_DIR). No Python is needed at run time. Idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."
version=3.17.0
lib="$PWD/.tools/mujoco-$version/lib"
if [ ! -e "$lib/libmujoco.so" ]; then
  mkdir -p "$lib" "$lib/../wheel"
  echo "installing libmujoco $version from PyPI (mujoco wheel, about 26 MB) into $lib" >&2
  python3 -m pip download --quiet --no-deps "mujoco==$version" --python-version 3.11 \
    --only-binary=:all: --platform manylinux_2_28_x86_64 -d "$lib/../wheel" >&2
  wheel=$(ls "$lib"/../wheel/mujoco-"$version"-*.whl | head -n 1)
  python3 - "$wheel" "$lib" "$version" <<'PY'
import sys, zipfile, shutil
wheel, lib, version = sys.argv[1:]
name = f"libmujoco.so.{version}"
with zipfile.ZipFile(wheel) as z, z.open(f"mujoco/{name}") as src, open(f"{lib}/{name}", "wb") as dst:
    shutil.copyfileobj(src, dst)
PY
  ln -sf "libmujoco.so.$version" "$lib/libmujoco.so"
  rm -rf "$lib/../wheel"
fi
echo "$lib"
