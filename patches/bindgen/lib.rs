//! An empty stand-in for the `bindgen` build-dependency of iceoryx2's POSIX layer
//! (`iceoryx2-pal-posix` 0.10), which uses it only on QNX: its build script's only call,
//! `bindgen::run`, and its `mod bindgen` are both under `#[cfg(target_os = "nto")]`, and on
//! every other target it binds the platform through the `libc` crate. Substituted in the
//! workspace's `[patch.crates-io]` so that a build on Linux does not compile bindgen and
//! libclang's bindings for nothing. A build on QNX must drop that patch, and this says so.

#[cfg(target_os = "nto")]
compile_error!(
    "patches/bindgen is an empty stand-in for Linux builds: on QNX iceoryx2 needs the real \
     bindgen; remove `bindgen` from [patch.crates-io] in the workspace's Cargo.toml"
);
