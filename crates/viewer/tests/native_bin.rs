//! The native binary refuses bad files before opening any window, naming the file.

#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use std::process::Command;

#[test]
fn bad_files_are_refused_with_the_file_named() {
    let dir = std::env::temp_dir().join(format!("hs-viewer-bin-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("broken.json");
    std::fs::write(
        &bad,
        "{\n  \"name\": \"x\",\n  \"common\": [],\n  \"branches\": 7\n}\n",
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_handsynth-viewer-native"))
        .arg(&bad)
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("broken.json"), "{err}");
    assert!(err.contains("line 4"), "{err}");

    let missing = dir.join("missing.json");
    let out = Command::new(env!("CARGO_BIN_EXE_handsynth-viewer-native"))
        .arg(&missing)
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("missing.json"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
