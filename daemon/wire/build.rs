//! Compiles proto/caricshop/v1/caricshop.proto with the vendored protoc, so
//! a machine without a system protoc builds it.

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR")?).join("../../proto");
    let proto = root.join("caricshop/v1/caricshop.proto");
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    // SAFETY: build scripts are single-threaded; prost-build reads PROTOC.
    unsafe { std::env::set_var("PROTOC", protoc_bin_vendored::protoc_bin_path()?) };
    tonic_prost_build::configure()
        .file_descriptor_set_path(out.join("caricshop_descriptor.bin"))
        .compile_protos(&[&proto], &[&root])?;
    println!("cargo:rerun-if-changed={}", proto.display());
    Ok(())
}
