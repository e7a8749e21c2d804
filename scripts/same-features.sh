#!/usr/bin/env bash
# Checks that the README's two commands share one build: every crate that `cargo run` (default
# features) compiles is resolved by `cargo test --features mujoco` (with the dev-dependencies)
# with the same features, so the test command recompiles nothing the first command built.
# Prints the crates whose features differ and exits 1 if there are any.
set -euo pipefail
cd "$(dirname "$0")/.."
tree() { cargo tree --locked -e normal,build "$@" -f '{p} {f}' --prefix none | sed 's/ (\*)$//' | sort -u; }
run=$(tree | grep -v '^dexplan ')
test=$(tree -e dev --features mujoco)
# Lines (crate, version, features) of the first build that the test build lacks.
missing=$(comm -23 <(echo "$run") <(echo "$test"))
if [ -n "$missing" ]; then
  echo "crates the test command builds with other features than the first command:"
  while IFS= read -r line; do
    crate=${line%% *}
    echo "  first command: $line"
    echo "$test" | grep "^$crate " | sed 's/^/  test command:  /'
  done <<< "$missing"
  exit 1
fi
echo "same features: the test command reuses every crate of the first command's build"
