//! Build script: with the `mujoco` feature, checks that libmujoco is where the setup script
//! puts it (a clear message instead of a linker error) and records its folder as the
//! binaries' run path, so no LD_LIBRARY_PATH is needed.

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if std::env::var_os("CARGO_FEATURE_MUJOCO").is_none() {
        return;
    }
    let dir = std::env::var("MUJOCO_DYNAMIC_LINK_DIR").unwrap_or_default();
    let lib = std::path::Path::new(&dir).join("libmujoco.so");
    if dir.is_empty() || !lib.exists() {
        panic!(
            "\n\nThe `mujoco` feature needs libmujoco 3.17.0. Install it with\n\n    \
             export MUJOCO_DYNAMIC_LINK_DIR=$(bash scripts/setup-mujoco.sh)\n\n\
             (it unpacks PyPI's mujoco==3.17.0 wheel into .tools/), then build again.\n\
             MUJOCO_DYNAMIC_LINK_DIR is now {dir:?}.\n\n"
        );
    }
    println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
}
