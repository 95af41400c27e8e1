//! Byte-for-byte comparison with the independent NumPy implementation `scripts/spec_reference.py`
//! (SPEC §4.3): the blobs mesh, and both ray sets for blobs and bunny. Skipped when `python3` with numpy
//! is not installed. The interpreter is `$BOXWOOD_PYTHON` (the test script points it at the project's
//! venv), else `python3`.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use boxwood_spec::{blobs, encode_rays, generate, RaySet};

fn script() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scripts/spec_reference.py"
    ))
}

fn python() -> Command {
    Command::new(std::env::var_os("BOXWOOD_PYTHON").unwrap_or_else(|| "python3".into()))
}

fn numpy_available() -> bool {
    let ok = python()
        .args(["-c", "import numpy"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        eprintln!("skipping: python3 with numpy is not available");
    }
    ok
}

/// Runs the script with `args` and returns the bytes it wrote to `out`.
fn reference(args: &[&str], out: &Path) -> Vec<u8> {
    let status = python()
        .arg(script())
        .args(args)
        .arg(out)
        .status()
        .expect("run the Python interpreter");
    assert!(status.success(), "spec_reference.py {args:?} failed");
    let bytes = std::fs::read(out).unwrap();
    std::fs::remove_file(out).unwrap();
    bytes
}

/// Compares without printing megabytes on failure.
fn assert_same(what: &str, ours: &[u8], theirs: &[u8]) {
    assert_eq!(ours.len(), theirs.len(), "{what}: sizes differ");
    if let Some(i) = ours.iter().zip(theirs).position(|(a, b)| a != b) {
        panic!("{what}: first difference at byte {i}");
    }
}

fn check_rays(name: &str, mesh_bytes: &[u8], dir: &Path) {
    let mesh = common::parse_mesh_bytes(mesh_bytes);
    let mesh_path = dir.join(format!("{name}.mesh"));
    std::fs::write(&mesh_path, mesh_bytes).unwrap();
    for set in RaySet::ALL {
        let ours = encode_rays(&generate(set, &mesh).unwrap()).unwrap();
        let out = dir.join(format!("{name}.{set}.rays"));
        let theirs = reference(&["rays", mesh_path.to_str().unwrap(), set.name()], &out);
        assert_same(&format!("{name} {set}"), &ours, &theirs);
    }
    std::fs::remove_file(&mesh_path).unwrap();
}

#[test]
fn rust_and_numpy_write_the_same_bytes() {
    if !numpy_available() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("boxwood-spec-cross-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();

    let blobs_bytes = common::mesh_bytes(&blobs());
    let theirs = reference(&["blobs"], &dir.join("blobs.mesh"));
    assert_same("blobs.mesh", &blobs_bytes, &theirs);
    check_rays("blobs", &blobs_bytes, &dir);

    if let Some(path) = common::shared_mesh("bunny") {
        check_rays(
            "bunny",
            &common::mesh_bytes(&common::load_ply_gz(&path)),
            &dir,
        );
    }
    std::fs::remove_dir(&dir).unwrap();
}
