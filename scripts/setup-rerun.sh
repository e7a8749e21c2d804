#!/usr/bin/env bash
# Installs the `rerun` command (viewer and `rerun rrd verify`) matching the rerun crate dexplan
# links (0.36.3) into .tools/, from PyPI's rerun-sdk wheel; no Python is needed to run it.
# Prints the path of the binary. Idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."
version=0.36.3
dest=".tools/rerun-$version"
bin="$dest/rerun"
if [ ! -x "$bin" ]; then
  mkdir -p "$dest/wheel"
  echo "installing rerun $version from PyPI (rerun-sdk wheel, about 160 MB) into $dest" >&2
  python3 -m pip download --quiet --no-deps "rerun-sdk==$version" -d "$dest/wheel" >&2
  wheel=$(ls "$dest"/wheel/rerun_sdk-"$version"-*.whl | head -n 1)
  python3 - "$wheel" "$bin" <<'PY'
import sys, zipfile, shutil, os
wheel, out = sys.argv[1], sys.argv[2]
with zipfile.ZipFile(wheel) as z, z.open("rerun_sdk/rerun_cli/rerun") as src, open(out, "wb") as dst:
    shutil.copyfileobj(src, dst)
os.chmod(out, 0o755)
PY
  rm -rf "$dest/wheel"
  "$bin" analytics disable >/dev/null 2>&1 || true
fi
echo "$PWD/$bin"
