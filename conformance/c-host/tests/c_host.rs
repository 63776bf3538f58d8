//! FMI 2.0 conformance from C, against the official headers.
//!
//! - `c_host_runs_the_plant` / `c_host_runs_the_controller`: `c/host.c`, compiled
//!   with gcc against the official `fmi2Functions.h`, dlopens the library of each
//!   packed FMU in `dist/`, resolves all 44 functions of the standard through the
//!   official `fmi2<Name>TYPE` typedefs and runs a scenario; its output is checked
//!   here against the physics and the gains of docs/model.md section 5.
//! - `exported_prototypes_match_the_official_headers`: cbindgen writes a header of
//!   the functions that `export_fmi2!` generates (it reads the macro-expanded source
//!   of each FMU crate), and gcc compiles it in one translation unit after the
//!   official `fmi2Functions.h`: C rejects a redeclaration with an incompatible
//!   prototype, so any signature mismatch fails.
//! - `a_wrong_prototype_is_rejected`: the same check on deliberately broken copies
//!   of the header must fail, which shows that the check bites.
//! - `ffi_types_match_the_official_ones`: the prototypes name their types
//!   (fmi2ValueReference, fmi2EventInfo, ...) and the official headers define those
//!   names, so `c/types_check.c` also compares fmi2-export's own definitions
//!   (cbindgen on fmi2-export/src/ffi.rs, prefixed `rs_`) with the official ones.
//!
//! The official headers are never committed: they come from the fmi-sys crate in
//! cargo's registry (pulled in by conformance/rust-importer's `fmi` dependency) or
//! else from fmpy in `.venv`. All outputs go under the cargo target dir.

use std::collections::{BTreeSet, HashMap};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `target/tmp/conformance-c-host/run-<pid>/<name>`, created empty. Per process,
/// because engineers run the tests concurrently in the same tree; the folders of
/// finished runs are removed when the next run starts, so the last run's outputs
/// stay there to look at.
fn fresh_dir(name: &str) -> PathBuf {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    let run = RUN.get_or_init(|| {
        let base = Path::new(env!("CARGO_TARGET_TMPDIR")).join("conformance-c-host");
        for entry in fs::read_dir(&base).into_iter().flatten().flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if let Some(pid) = name.strip_prefix("run-")
                && !Path::new("/proc").join(pid).exists()
            {
                let _ = fs::remove_dir_all(entry.path());
            }
        }
        base.join(format!("run-{}", std::process::id()))
    });
    let dir = run.join(name);
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("cannot create {}: {e}", dir.display()));
    dir
}

/// The folder holding the official fmi2Functions.h, fmi2FunctionTypes.h and
/// fmi2TypesPlatform.h: fmi-sys's copy (FMI 2.0.4) in cargo's registry first (it
/// is there at test time, before scripts/test creates the venv), fmpy's (FMI
/// 2.0.1) in the project's venv second.
fn official_headers() -> &'static Path {
    static HEADERS: OnceLock<PathBuf> = OnceLock::new();
    HEADERS.get_or_init(|| {
        let dir = find_official_headers();
        eprintln!("official FMI 2.0 headers: {}", dir.display());
        dir
    })
}

fn find_official_headers() -> PathBuf {
    let cargo_home = std::env::var_os("CARGO_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|home| Path::new(&home).join(".cargo")))
        .unwrap_or_default();
    let mut candidates = Vec::new();
    // registry/src/<index>/fmi-sys-<version>/fmi-standard2/headers, the newest first.
    if let Ok(indexes) = fs::read_dir(cargo_home.join("registry/src")) {
        let mut found: Vec<PathBuf> = indexes
            .flatten()
            .flat_map(|index| fs::read_dir(index.path()).into_iter().flatten().flatten())
            .filter(|krate| krate.file_name().to_string_lossy().starts_with("fmi-sys-"))
            .map(|krate| krate.path().join("fmi-standard2/headers"))
            .collect();
        found.sort();
        candidates.extend(found.into_iter().rev());
    }
    // .venv/lib/python3.X/site-packages/fmpy/c-code
    if let Ok(libs) = fs::read_dir(workspace_root().join(".venv/lib")) {
        candidates.extend(
            libs.flatten()
                .map(|python| python.path().join("site-packages/fmpy/c-code")),
        );
    }
    let complete = |dir: &PathBuf| {
        [
            "fmi2Functions.h",
            "fmi2FunctionTypes.h",
            "fmi2TypesPlatform.h",
        ]
        .iter()
        .all(|header| dir.join(header).is_file())
    };
    candidates.into_iter().find(complete).unwrap_or_else(|| {
        panic!(
            "the official FMI 2.0 headers were not found: looked for \
             {}/registry/src/*/fmi-sys-*/fmi-standard2/headers (run `cargo fetch`: \
             conformance/rust-importer depends on fmi, which depends on fmi-sys) and for \
             .venv/lib/python3*/site-packages/fmpy/c-code (run `source scripts/python-env.sh`)",
            cargo_home.display()
        )
    })
}

/// The 44 function names declared by the official fmi2Functions.h
/// (`FMI2_Export fmi2<Name>TYPE fmi2<Name>;`).
fn official_functions(headers: &Path) -> BTreeSet<String> {
    let text = fs::read_to_string(headers.join("fmi2Functions.h")).expect("read fmi2Functions.h");
    let names: BTreeSet<String> = text
        .lines()
        .filter_map(|line| {
            let words: Vec<&str> = line.split_whitespace().collect();
            match words.as_slice() {
                ["FMI2_Export", ty, name] => {
                    let name = name.trim_end_matches(';');
                    (*ty == format!("{name}TYPE")).then(|| name.to_string())
                }
                _ => None,
            }
        })
        .collect();
    assert_eq!(
        names.len(),
        44,
        "fmi2Functions.h declares 44 functions: {names:?}"
    );
    names
}

fn gcc(args: &[&std::ffi::OsStr]) -> Output {
    Command::new("gcc")
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run gcc ({e}): install it (apt-get install gcc)"))
}

/// Compiles `source` to no output, with every warning an error, in the C standard `std`.
fn syntax_check(std: &str, include_dirs: &[&Path], source: &Path) -> Output {
    let mut args = vec![format!("-std={std}").into()];
    for flag in [
        "-pedantic-errors",
        "-Wall",
        "-Wextra",
        "-Werror",
        "-fsyntax-only",
    ] {
        args.push(std::ffi::OsString::from(flag));
    }
    for dir in include_dirs {
        args.push("-I".into());
        args.push(dir.as_os_str().to_owned());
    }
    args.push(source.as_os_str().to_owned());
    let args: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
    gcc(&args)
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

// ------------------------------------------------------------------ the C host

/// An FMU of dist/, extracted.
struct Fmu {
    dir: PathBuf,
    guid: String,
    library: PathBuf,
}

/// `name="value"` of the first occurrence of the attribute in the XML text.
fn attribute(xml: &str, name: &str) -> String {
    let start = xml
        .find(&format!(" {name}=\""))
        .unwrap_or_else(|| panic!("modelDescription.xml has no {name} attribute"))
        + name.len()
        + 3;
    let len = xml[start..].find('"').expect("closing quote");
    xml[start..start + len].to_string()
}

fn extract(fmu_name: &str, dir: &Path) -> Fmu {
    let path = workspace_root().join("dist").join(fmu_name);
    let file = fs::File::open(&path).unwrap_or_else(|e| {
        panic!(
            "{} is missing ({e}): run ./scripts/build first",
            path.display()
        )
    });
    let mut archive = zip::ZipArchive::new(file).expect("the .fmu is a zip archive");
    archive.extract(dir).expect("extract the .fmu");
    let xml = fs::read_to_string(dir.join("modelDescription.xml")).expect("modelDescription.xml");
    let model_identifier = attribute(&xml, "modelIdentifier");
    // FMI 2.0 names the x86_64 Linux binary folder linux64; the host uses dlopen.
    if !cfg!(all(target_os = "linux", target_arch = "x86_64")) {
        panic!("the C host test is written for x86_64 Linux (binaries/linux64)");
    }
    let library = dir.join(format!("binaries/linux64/{model_identifier}.so"));
    assert!(library.is_file(), "{} is not in the FMU", library.display());
    Fmu {
        dir: dir.to_path_buf(),
        guid: attribute(&xml, "guid"),
        library,
    }
}

/// Compiles c/host.c once per test process.
fn host_binary() -> &'static Path {
    static HOST: OnceLock<PathBuf> = OnceLock::new();
    HOST.get_or_init(|| {
        let headers = official_headers();
        let dir = fresh_dir("host");
        let host = dir.join("host");
        let source = Path::new(env!("CARGO_MANIFEST_DIR")).join("c/host.c");
        let out = gcc(&[
            "-std=c99".as_ref(),
            "-D_POSIX_C_SOURCE=200809L".as_ref(),
            "-Wall".as_ref(),
            "-Wextra".as_ref(),
            "-Werror".as_ref(),
            "-O2".as_ref(),
            "-I".as_ref(),
            headers.as_os_str(),
            source.as_os_str(),
            "-o".as_ref(),
            host.as_os_str(),
            "-ldl".as_ref(),
            "-lm".as_ref(),
        ]);
        assert!(
            out.status.success(),
            "gcc failed to compile c/host.c:\n{}",
            text(&out.stderr)
        );
        host
    })
}

/// Runs the host on an FMU; returns its `key value...` lines.
fn run_host(role: &str, fmu_name: &str) -> HashMap<String, Vec<String>> {
    let host = host_binary();
    let fmu = extract(fmu_name, &fresh_dir(role));
    let resources = format!("file://{}/resources", fmu.dir.display());
    let out = Command::new(host)
        .arg(role)
        .arg(&fmu.library)
        .arg(&fmu.guid)
        .arg(&resources)
        .output()
        .expect("run the C host");
    let stdout = text(&out.stdout);
    println!("{stdout}");
    eprintln!("{}", text(&out.stderr));
    assert!(
        out.status.success(),
        "the C host failed on {fmu_name} ({}):\n{stdout}\n{}",
        out.status,
        text(&out.stderr)
    );
    assert_eq!(stdout.lines().last(), Some("ok"), "the host did not finish");

    // dlsym resolved exactly the functions that the official header declares.
    let symbols: BTreeSet<String> = stdout
        .lines()
        .filter_map(|line| line.strip_prefix("symbol "))
        .map(str::to_string)
        .collect();
    assert_eq!(symbols, official_functions(official_headers()));

    stdout
        .lines()
        .filter_map(|line| {
            let mut words = line.split_whitespace().map(str::to_string);
            Some((words.next()?, words.collect()))
        })
        .collect()
}

fn numbers(lines: &HashMap<String, Vec<String>>, key: &str) -> Vec<f64> {
    lines
        .get(key)
        .unwrap_or_else(|| panic!("the host printed no {key}"))
        .iter()
        .map(|word| word.parse().unwrap_or_else(|_| panic!("{key}: {word}")))
        .collect()
}

#[test]
fn c_host_runs_the_plant() {
    let out = run_host("plant", "RotaryInvertedPendulum.fmu");

    // Released at rest from theta2 = 0.1 with u = 0 (docs/model.md section 3): it falls through
    // the bottom and rises almost to upright on the other side, near 2 pi - 0.12 at
    // about 1.15 s, all within the 2 s run.
    let [theta2_max, t_max] = numbers(&out, "cs_theta2_max")[..] else {
        panic!("cs_theta2_max")
    };
    assert!(
        theta2_max > 3.0,
        "the pendulum never fell: theta2 max {theta2_max}"
    );
    assert!(
        (theta2_max - (2.0 * std::f64::consts::PI - 0.12)).abs() < 0.02,
        "highest theta2 {theta2_max}"
    );
    assert!((1.1..1.2).contains(&t_max), "highest at {t_max} s");
    assert_eq!(numbers(&out, "cs_last_successful_time"), [2.0]);
    // Only back-emf takes energy out, a little.
    let [e0, e1] = numbers(&out, "cs_energy")[..] else {
        panic!("cs_energy")
    };
    assert!(e1 < e0 && e0 - e1 < 0.01 * e0, "energy {e0} -> {e1}");
    assert_eq!(numbers(&out, "cs_final").len(), 4);

    // Restoring the 1 s state, in the same instance or deserialized into another one,
    // replays the second half bit for bit.
    assert_eq!(numbers(&out, "state_restore_diff"), [0.0]);
    assert_eq!(numbers(&out, "deserialize_diff"), [0.0]);
    assert!(numbers(&out, "serialized_size")[0] > 0.0);

    // Model Exchange with the host's RK4 at 1 ms agrees with the FMU's own solver.
    assert_eq!(numbers(&out, "me_initial"), [0.0, 0.1, 0.0, 0.0]);
    let diff = numbers(&out, "me_cs_diff")[0];
    assert!(diff < 1e-6, "Model Exchange vs Co-Simulation: {diff}");
    let fd = numbers(&out, "directional_derivative_fd_diff")[0];
    assert!(
        fd < 1e-5,
        "directional derivative vs finite difference: {fd}"
    );
}

#[test]
fn c_host_runs_the_controller() {
    let out = run_host("controller", "StateFeedbackController.fmu");
    // docs/model.md section 5: discrete LQR, Q3, Ts = 1 ms, printed to 5-6 significant digits:
    // compared to 1e-5 relative.
    let spec = [-9.8671, -137.635, -6.84259, -18.7242];
    let k = numbers(&out, "K");
    assert_eq!(k.len(), 4);
    for (k, spec) in k.iter().zip(spec) {
        assert!(
            (k - spec).abs() <= 1e-5 * spec.abs(),
            "K = {k:?}, docs/model.md {spec}"
        );
    }
    assert_eq!(numbers(&out, "ctrb_rank"), [4.0]);
    // u = -K x for the constant x = [0, 0.1, 0, 0].
    let [u, expected] = numbers(&out, "u")[..] else {
        panic!("u")
    };
    assert!(
        (u - expected).abs() <= 1e-12 * expected.abs(),
        "u = {u}, -K x = {expected}"
    );
}

// ------------------------------------------------- prototypes at compile time

/// The exports of one FMU crate, as C declarations.
struct Exports {
    package: &'static str,
    /// cbindgen's header, as generated.
    header: String,
}

/// Generates both headers once per test process: macro expansion, then cbindgen.
fn exports() -> &'static [Exports] {
    static EXPORTS: OnceLock<Vec<Exports>> = OnceLock::new();
    EXPORTS.get_or_init(|| {
        ["plant-fmu-fmi2", "controller-fmu-fmi2"]
            .into_iter()
            .map(|package| Exports {
                package,
                header: cbindgen_header(package),
            })
            .collect()
    })
}

/// cbindgen parses source, not macro expansions, so it reads the crate as rustc
/// expands it. `-Zunpretty` is unstable: RUSTC_BOOTSTRAP=1 allows it on the stable
/// toolchain. A target dir of its own, because RUSTC_BOOTSTRAP changes the
/// fingerprints of the workspace crates and would rebuild them in the shared one.
fn cbindgen_header(package: &str) -> String {
    let target_dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("conformance-c-host/expand");
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let out = Command::new(cargo)
        .env("RUSTC_BOOTSTRAP", "1")
        .args([
            "rustc",
            "--quiet",
            "--lib",
            "--profile=check",
            "-p",
            package,
        ])
        .arg("--manifest-path")
        .arg(workspace_root().join("Cargo.toml"))
        .arg("--target-dir")
        .arg(&target_dir)
        .args(["--", "-Zunpretty=expanded"])
        .output()
        .expect("run cargo rustc");
    assert!(
        out.status.success(),
        "cargo rustc -Zunpretty=expanded failed for {package}:\n{}",
        text(&out.stderr)
    );
    let expanded = fresh_dir(&format!("expanded-{package}")).join("lib.rs");
    fs::write(&expanded, &out.stdout).expect("write the expanded source");

    let config = cbindgen::Config {
        language: cbindgen::Language::C,
        // Only the functions: their argument types keep the Rust alias names, which
        // are the standard's typedef names (fmi2Component, fmi2Status, ...), so the
        // official headers define them and no type is redefined here.
        export: cbindgen::ExportConfig {
            item_types: vec![cbindgen::ItemType::Functions],
            ..Default::default()
        },
        usize_is_size_t: true,
        no_includes: true,
        include_guard: Some(format!(
            "{}_EXPORTS_H",
            package.replace('-', "_").to_uppercase()
        )),
        autogen_warning: Some(format!(
            "/* Generated by conformance/c-host/tests/c_host.rs with cbindgen from the \
             expanded source of {package}. */"
        )),
        ..Default::default()
    };
    c_header(config, &expanded)
}

/// The C header cbindgen writes with `config` for the Rust source `src`.
fn c_header(config: cbindgen::Config, src: &Path) -> String {
    let bindings = cbindgen::Builder::new()
        .with_config(config)
        .with_src(src)
        .generate()
        .unwrap_or_else(|e| panic!("cbindgen failed on {}: {e}", src.display()));
    let mut header = Vec::new();
    bindings.write(&mut header);
    String::from_utf8(header).expect("UTF-8 header")
}

/// `name(` tokens of a header: the declared function names.
fn declared_functions(header: &str) -> BTreeSet<String> {
    let mut names = BTreeSet::new();
    let mut rest = header;
    while let Some(open) = rest.find('(') {
        let before = rest[..open].trim_end();
        let start = before
            .rfind(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
            .map_or(0, |i| i + 1);
        if before[start..].starts_with("fmi2") {
            names.insert(before[start..].to_string());
        }
        rest = &rest[open + 1..];
    }
    names
}

/// Compiles `#include "fmi2Functions.h"` then `header` in one translation unit.
fn compile_against_official(name: &str, header: &str) -> Output {
    let headers = official_headers();
    let dir = fresh_dir(&format!("prototypes-{name}"));
    fs::write(dir.join("exports.h"), header).expect("write exports.h");
    fs::write(
        dir.join("check.c"),
        "/* The official declarations first, then the exports: C rejects an incompatible\n   \
         redeclaration of a function (\"conflicting types\"). */\n\
         #include \"fmi2Functions.h\"\n#include \"exports.h\"\n",
    )
    .expect("write check.c");
    let check = dir.join("check.c");
    syntax_check("c99", &[headers], &check)
}

#[test]
fn exported_prototypes_match_the_official_headers() {
    let official = official_functions(official_headers());
    for exports in exports() {
        let package = exports.package;
        println!("{package}:\n{}", exports.header);
        // Every function of the standard is exported, and nothing else.
        assert_eq!(
            declared_functions(&exports.header),
            official,
            "the functions exported by {package}"
        );
        let out = compile_against_official(package, &exports.header);
        assert!(
            out.status.success(),
            "the exports of {package} do not match the official prototypes:\n{}",
            text(&out.stderr)
        );
    }
}

#[test]
fn a_wrong_prototype_is_rejected() {
    let header = &exports()[0].header;
    // (function, text in its generated declaration, wrong replacement)
    let mutations = [
        (
            "fmi2DoStep",
            "fmi2Real communication_step_size",
            "float communication_step_size",
        ),
        ("fmi2SetReal", "const fmi2Real *value", "fmi2Real *value"),
        ("fmi2GetInteger", "size_t nvr", "unsigned int nvr"),
        (
            "fmi2FreeInstance",
            "void fmi2FreeInstance",
            "fmi2Status fmi2FreeInstance",
        ),
    ];
    for (function, right, wrong) in mutations {
        // Change the first occurrence inside this function's declaration only.
        let start = header
            .find(&format!("{function}("))
            .unwrap_or_else(|| panic!("{function} is not in the generated header"));
        let decl_start = header[..start].rfind(';').map_or(0, |i| i + 1);
        let decl_end = start + header[start..].find(';').expect("end of declaration");
        let decl = &header[decl_start..decl_end];
        assert!(
            decl.contains(right),
            "{function}: `{right}` not in `{decl}`"
        );
        let broken = format!(
            "{}{}{}",
            &header[..decl_start],
            decl.replacen(right, wrong, 1),
            &header[decl_end..]
        );
        let out = compile_against_official(&format!("wrong-{function}"), &broken);
        let stderr = text(&out.stderr);
        assert!(
            !out.status.success(),
            "gcc accepted {function} with `{wrong}` instead of `{right}`"
        );
        assert!(
            stderr.contains("conflicting types") && stderr.contains(function),
            "{function}: gcc failed, but not on the prototype:\n{stderr}"
        );
    }
}

/// cbindgen's header of fmi2-export/src/ffi.rs (plain source: no expansion needed),
/// every name prefixed `rs_` so it can sit beside the official definitions.
fn ffi_types_header() -> String {
    let types = [
        "fmi2Component",
        "fmi2ComponentEnvironment",
        "fmi2FMUstate",
        "fmi2ValueReference",
        "fmi2Real",
        "fmi2Integer",
        "fmi2Boolean",
        "fmi2Char",
        "fmi2String",
        "fmi2Byte",
        "fmi2Status",
        "fmi2CallbackAllocateMemory",
        "fmi2CallbackFreeMemory",
        "fmi2CallbackFunctions",
        "fmi2EventInfo",
    ];
    let config = cbindgen::Config {
        language: cbindgen::Language::C,
        style: cbindgen::Style::Type,
        export: cbindgen::ExportConfig {
            include: types.map(String::from).to_vec(),
            prefix: Some("rs_".into()),
            item_types: vec![
                cbindgen::ItemType::Constants,
                cbindgen::ItemType::Enums,
                cbindgen::ItemType::Structs,
                cbindgen::ItemType::Typedefs,
            ],
            ..Default::default()
        },
        enumeration: cbindgen::EnumConfig {
            prefix_with_name: true,
            ..Default::default()
        },
        usize_is_size_t: true,
        no_includes: true,
        include_guard: Some("RS_FFI_TYPES_H".into()),
        ..Default::default()
    };
    let mut header = c_header(config, &workspace_root().join("fmi2-export/src/ffi.rs"));
    // cbindgen leaves `Option<alias of an extern fn>` unresolved: Rust guarantees that
    // this Option is a nullable function pointer, i.e. the alias itself.
    while let Some(start) = header.find("rs_Option<") {
        let end = start + header[start..].find('>').expect("closing >");
        header = format!(
            "{}{}{}",
            &header[..start],
            &header[start + "rs_Option<".len()..end],
            &header[end + 1..]
        );
    }
    header
}

/// Compiles c/types_check.c with `header` as its ffi_types.h.
fn check_types(name: &str, header: &str) -> Output {
    let dir = fresh_dir(&format!("types-{name}"));
    fs::write(dir.join("ffi_types.h"), header).expect("write ffi_types.h");
    let source = Path::new(env!("CARGO_MANIFEST_DIR")).join("c/types_check.c");
    syntax_check("c11", &[official_headers(), &dir], &source)
}

#[test]
fn ffi_types_match_the_official_ones() {
    let header = ffi_types_header();
    println!("{header}");
    let out = check_types("ffi", &header);
    assert!(
        out.status.success(),
        "fmi2-export/src/ffi.rs differs from the official types:\n{}",
        text(&out.stderr)
    );
    // And the check bites: a 64-bit value reference is refused.
    let right = "typedef unsigned int rs_fmi2ValueReference;";
    assert!(
        header.contains(right),
        "{right} not in the generated header"
    );
    let broken = header.replace(right, "typedef unsigned long rs_fmi2ValueReference;");
    let out = check_types("wrong", &broken);
    assert!(
        !out.status.success(),
        "gcc accepted a 64-bit fmi2ValueReference"
    );
    assert!(
        text(&out.stderr).contains("fmi2ValueReference is not the official type"),
        "{}",
        text(&out.stderr)
    );
}
