//! No code: this crate exists for its `Cargo.toml`, which asks for the
//! features the core's dependencies are built with in every native build of
//! `cargo xtask test`, so that cargo builds the core and its physics once
//! (the reasons and the check are in that file and docs/ci.md).
