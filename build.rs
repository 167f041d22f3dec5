//! Link HDF5's high-level library (dimension scales, `H5DS*`) beside the core library that
//! hdf5-metno-sys links. Debian names it `hdf5_serial_hl`, most others `hdf5_hl`; when
//! neither is found the run files are written without dimension scales (cfg `no_hdf5_hl`).

use std::path::Path;

fn main() {
    println!("cargo:rustc-check-cfg=cfg(no_hdf5_hl)");
    println!("cargo:rerun-if-env-changed=HDF5_DIR");
    let mut dirs: Vec<String> = vec![
        "/usr/lib/x86_64-linux-gnu".into(),
        "/usr/lib/aarch64-linux-gnu".into(),
        "/usr/lib/x86_64-linux-gnu/hdf5/serial".into(),
        "/usr/lib64".into(),
        "/usr/lib".into(),
        "/usr/local/lib".into(),
        "/opt/homebrew/lib".into(),
    ];
    if let Ok(d) = std::env::var("HDF5_DIR") {
        dirs.insert(0, format!("{d}/lib"));
    }
    for dir in &dirs {
        for (name, file) in [
            ("hdf5_serial_hl", "libhdf5_serial_hl.so"),
            ("hdf5_hl", "libhdf5_hl.so"),
            ("hdf5_hl", "libhdf5_hl.dylib"),
        ] {
            if Path::new(dir).join(file).exists() {
                println!("cargo:rustc-link-search=native={dir}");
                println!("cargo:rustc-link-lib=dylib={name}");
                return;
            }
        }
    }
    println!("cargo:rustc-cfg=no_hdf5_hl");
    println!("cargo:warning=HDF5 high-level library not found: run files get no dimension scales");
}
