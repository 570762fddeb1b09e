//! Builds the C++17 backend (`cpp/src/**/*.cc`) and the cxx bridge (`src/ffi.rs`) against
//! Debian's PCL, OctoMap, OpenCV, Eigen and Ceres.
//!
//! - Always `-O2`, also in dev and test profiles (Ceres AutoDiff at -O0 is very slow).
//! - `-Wall -Wextra` for our code; third-party headers come in with `-isystem`, so only our
//!   own warnings show. `RDH_WERROR=1` turns warnings into errors (for CI);
//!   `RDH_SANITIZE=address,undefined` instruments the core (`scripts/test-sanitize`).
//! - Reruns only when `cpp/` or `src/ffi.rs` change (or the features: `cpp/src/ffi/test_hooks/`
//!   is compiled only with the feature `test-hooks`).
//! - Libraries are found with pkg-config (`opencv4`, `pcl_common`, `pcl_filters`, `octomap`,
//!   `eigen3`); Ceres has no .pc file, so `ceres` and `glog` are linked by name after checking
//!   their headers exist. A missing package stops the build with a hint to run `scripts/setup`.

use std::path::{Path, PathBuf};

const SETUP_HINT: &str = "run `scripts/setup` to install the Debian packages \
     (libopencv-dev libceres-dev liboctomap-dev libpcl-dev libeigen3-dev)";

/// Include directories, library search paths and libraries, in link order.
#[derive(Default)]
struct Deps {
    include_dirs: Vec<PathBuf>,
    link_paths: Vec<PathBuf>,
    libs: Vec<String>,
}

impl Deps {
    fn add_include(&mut self, dir: PathBuf) {
        // `-isystem /usr/include` would reorder the default search path and break libstdc++'s
        // `#include_next`; those directories are system directories already.
        let default = [Path::new("/usr/include"), Path::new("/usr/local/include")];
        if !default.contains(&dir.as_path()) && !self.include_dirs.contains(&dir) {
            self.include_dirs.push(dir);
        }
    }

    fn add_link_path(&mut self, dir: PathBuf) {
        if !self.link_paths.contains(&dir) {
            self.link_paths.push(dir);
        }
    }

    /// A library named again moves to the end: it must follow everything that needs it.
    fn add_lib(&mut self, lib: &str) {
        self.libs.retain(|l| l != lib);
        self.libs.push(lib.to_owned());
    }

    /// Probe a pkg-config package; `only_libs` restricts which of its libraries are linked.
    fn probe(&mut self, package: &str, only_libs: Option<&[&str]>) {
        let lib = match pkg_config::Config::new()
            .cargo_metadata(false)
            .print_system_libs(false)
            .probe(package)
        {
            Ok(lib) => lib,
            Err(e) => fail(&format!("pkg-config package `{package}` not found: {e}")),
        };
        for dir in lib.include_paths {
            self.add_include(dir);
        }
        for dir in lib.link_paths {
            self.add_link_path(dir);
        }
        match only_libs {
            Some(names) => {
                for name in names {
                    if !lib.libs.iter().any(|l| l == name) {
                        fail(&format!(
                            "pkg-config package `{package}` has no library `{name}`"
                        ));
                    }
                    self.add_lib(name);
                }
            }
            None => {
                for name in &lib.libs {
                    self.add_lib(name);
                }
            }
        }
    }
}

fn fail(message: &str) -> ! {
    eprintln!("error: {message}\nhint: {SETUP_HINT}");
    std::process::exit(1);
}

/// Ceres and glog: no .pc files on Debian; check the headers are there, link by name.
fn probe_ceres(deps: &mut Deps) {
    let include_roots = [Path::new("/usr/include"), Path::new("/usr/local/include")];
    for header in ["ceres/ceres.h", "glog/logging.h"] {
        if !include_roots.iter().any(|root| root.join(header).is_file()) {
            fail(&format!(
                "header <{header}> not found in /usr/include or /usr/local/include"
            ));
        }
    }
    deps.add_lib("ceres");
    deps.add_lib("glog");
}

/// Every `.cc` file below `dir`, sorted so the build is reproducible.
fn cc_files(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let entries = match std::fs::read_dir(&d) {
            Ok(entries) => entries,
            Err(e) => fail(&format!("cannot list {}: {e}", d.display())),
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "cc") {
                files.push(path);
            }
        }
    }
    files.sort();
    files
}

fn main() {
    println!("cargo:rerun-if-changed=cpp");
    println!("cargo:rerun-if-changed=src/ffi.rs");
    println!("cargo:rerun-if-env-changed=RDH_WERROR");
    println!("cargo:rerun-if-env-changed=RDH_SANITIZE");

    let mut deps = Deps::default();
    deps.probe("eigen3", Some(&[]));
    deps.probe(
        "opencv4",
        Some(&[
            "opencv_calib3d",
            "opencv_features2d",
            "opencv_imgproc",
            "opencv_core",
        ]),
    );
    deps.probe("pcl_common", None);
    deps.probe("pcl_filters", None);
    deps.probe("octomap", None);
    probe_ceres(&mut deps);

    let mut sources = cc_files(Path::new("cpp/src"));
    if sources.is_empty() {
        fail("no C++ sources found under cpp/src");
    }
    // The test hooks' adapters exist only with the cargo feature that declares them in the
    // bridge; without it their shared structs are not generated.
    if std::env::var_os("CARGO_FEATURE_TEST_HOOKS").is_none() {
        sources.retain(|p| !p.starts_with("cpp/src/ffi/test_hooks"));
    }

    let mut build = cxx_build::bridge("src/ffi.rs");
    build
        .files(&sources)
        .include("cpp/include")
        .std("c++17")
        .opt_level(2)
        // No debug info in any profile (the sanitiser build below adds it): with it, every test
        // binary carried ~80 MB of DWARF for the core, and compiling and linking it is slower.
        .debug(false)
        .warnings(false)
        .extra_warnings(false)
        .flag("-Wall")
        .flag("-Wextra")
        // OctoMap's header templates print debug chatter to stderr unless this is defined.
        .define("OCTOMAP_NODEBUGOUT", None);
    for dir in &deps.include_dirs {
        build.flag(format!("-isystem{}", dir.display()));
    }
    if std::env::var_os("RDH_WERROR").is_some_and(|v| v != "0" && !v.is_empty()) {
        build.flag("-Werror");
    }
    // RDH_SANITIZE=address,undefined (scripts/test-sanitize): the C++ core is instrumented and
    // every binary of this package links the sanitiser runtimes; a report stops the process.
    if let Some(list) = std::env::var("RDH_SANITIZE").ok().filter(|v| !v.is_empty()) {
        build
            .flag(format!("-fsanitize={list}"))
            .flag("-fno-sanitize-recover=all")
            .flag("-fno-omit-frame-pointer")
            .flag("-g")
            // Eigen assumes glibc's malloc is 16-byte aligned except under AddressSanitizer,
            // where it switches to its own aligned blocks; Debian's uninstrumented PCL and Ceres
            // allocate the plain way, so the core must keep the same allocation ABI.
            .define("EIGEN_MALLOC_ALREADY_ALIGNED", "1");
        // Rust links with -nodefaultlibs, so the compiler driver adds no sanitiser runtime:
        // name each one.
        println!("cargo:rustc-link-arg=-Wl,--no-as-needed");
        for sanitizer in list.split(',') {
            match sanitizer.trim() {
                "address" => println!("cargo:rustc-link-arg=-lasan"),
                "undefined" => println!("cargo:rustc-link-arg=-lubsan"),
                other => fail(&format!(
                    "RDH_SANITIZE: `{other}` is not address or undefined"
                )),
            }
        }
    }
    // The static library is announced first, so the shared libraries it needs follow it on the
    // linker's command line.
    build.compile("rdhslam_cpp");

    for dir in &deps.link_paths {
        println!("cargo:rustc-link-search=native={}", dir.display());
    }
    for lib in &deps.libs {
        println!("cargo:rustc-link-lib={lib}");
    }
}
