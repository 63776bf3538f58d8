//! Packing a `.fmu`: a zip archive with the XML, the binary, the documentation
//! and, when given, the icon (FMI 2.0 `model.png`; FMI 3.0
//! `terminalsAndIcons/icon.png` beside the terminals of `terminalsAndIcons.xml`).

use std::io::Write;
use std::path::Path;

use crate::{ModelInfo, doc, terminals, xml};

/// The standard an FMU is packed for: its XML and its platform folder names differ.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FmiVersion {
    V2,
    V3,
}

impl FmiVersion {
    /// The modelDescription.xml of `info` for this standard.
    pub fn model_description_xml(self, info: &ModelInfo) -> String {
        xml::model_description_xml(info, self)
    }

    /// The standard and interfaces, as the documentation page names them.
    pub fn label(self, info: &ModelInfo) -> String {
        let interfaces = if info.capabilities.model_exchange {
            "Co-Simulation and Model Exchange"
        } else {
            "Co-Simulation"
        };
        match self {
            FmiVersion::V2 => format!("FMI 2.0 {interfaces}"),
            FmiVersion::V3 => format!(
                "FMI 3.0 {interfaces} (the independent variable time has value reference {})",
                info.time_value_reference()
            ),
        }
    }

    /// The platform folder under `binaries/` of the machine that builds: FMI 2.0
    /// names (`linux64`, `win64`, `darwin64`) or FMI 3.0 platform tuples
    /// (`x86_64-linux`, `x86_64-windows`, `aarch64-darwin`, ...).
    pub fn platform_folder(self) -> String {
        let os = std::env::consts::OS;
        match self {
            FmiVersion::V2 => match os {
                "windows" => "win64",
                "macos" => "darwin64",
                _ => "linux64",
            }
            .to_owned(),
            FmiVersion::V3 => {
                let os = if os == "macos" { "darwin" } else { os };
                format!("{}-{os}", std::env::consts::ARCH)
            }
        }
    }
}

/// The FMI 2.0 platform folder of the machine that builds (`linux64`, `win64`, `darwin64`).
pub fn platform_folder() -> String {
    FmiVersion::V2.platform_folder()
}

/// The file name of the shared library for this platform.
pub fn library_file_name(model_identifier: &str) -> String {
    format!(
        "{model_identifier}{}",
        match std::env::consts::OS {
            "windows" => ".dll",
            "macos" => ".dylib",
            _ => ".so",
        }
    )
}

/// Writes `out` as the FMU of `info`, with the built library `binary` inside
/// `binaries/<platform>/` under the name the standard expects.
pub fn write_fmu(
    info: &ModelInfo,
    binary: &Path,
    out: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    write_fmu_for(FmiVersion::V2, info, binary, None, out)
}

/// The width and height of a PNG image, or why it is not one.
pub fn png_size(bytes: &[u8]) -> Result<(u32, u32), String> {
    const SIGNATURE: &[u8] = b"\x89PNG\r\n\x1a\n";
    if bytes.len() < 24 || &bytes[..8] != SIGNATURE || &bytes[12..16] != b"IHDR" {
        return Err("not a PNG image".into());
    }
    let word = |at: usize| u32::from_be_bytes(bytes[at..at + 4].try_into().expect("4 bytes"));
    Ok((word(16), word(20)))
}

/// The smallest icon packed: FMI 3.0 recommends at least 100 x 100 pixels.
pub const ICON_MIN_PIXELS: u32 = 100;

/// Writes `out` as the FMU of `info` for `version` (its XML and platform
/// folder), with the PNG `icon` where one is given.
pub fn write_fmu_for(
    version: FmiVersion,
    info: &ModelInfo,
    binary: &Path,
    icon: Option<&Path>,
    out: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    info.check()?;
    // Read before `out` is created: a missing input leaves the FMU there untouched.
    let bytes = std::fs::read(binary)
        .map_err(|e| format!("cannot read the built library {}: {e}", binary.display()))?;
    let icon = icon
        .map(|path| {
            let png = std::fs::read(path)
                .map_err(|e| format!("cannot read the icon {}: {e}", path.display()))?;
            match png_size(&png) {
                Ok((w, h)) if w >= ICON_MIN_PIXELS && h >= ICON_MIN_PIXELS => Ok(png),
                Ok((w, h)) => Err(format!(
                    "the icon {} is {w} x {h} pixels: at least {ICON_MIN_PIXELS} x {ICON_MIN_PIXELS} are needed",
                    path.display()
                )),
                Err(why) => Err(format!("the icon {}: {why}", path.display())),
            }
        })
        .transpose()?;
    let file =
        std::fs::File::create(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    // A fixed timestamp: the same sources give the same .fmu bytes.
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .last_modified_time(zip::DateTime::default());

    zip.start_file("modelDescription.xml", options)?;
    zip.write_all(version.model_description_xml(info).as_bytes())?;

    let library = library_file_name(info.model_identifier);
    zip.start_file(
        format!("binaries/{}/{library}", version.platform_folder()),
        options,
    )?;
    zip.write_all(&bytes)?;

    zip.start_file("documentation/index.html", options)?;
    zip.write_all(doc::index_html(info, &version.label(info)).as_bytes())?;

    match version {
        FmiVersion::V2 => {
            if let Some(png) = &icon {
                zip.start_file("model.png", options)?;
                zip.write_all(png)?;
            }
        }
        FmiVersion::V3 => {
            if let Some(png) = &icon {
                zip.start_file("terminalsAndIcons/icon.png", options)?;
                zip.write_all(png)?;
            }
            if icon.is_some() || !info.terminals.is_empty() {
                zip.start_file("terminalsAndIcons/terminalsAndIcons.xml", options)?;
                let xml = terminals::terminals_and_icons_xml(info, icon.is_some());
                zip.write_all(xml.as_bytes())?;
            }
        }
    }
    zip.finish()?;
    Ok(())
}

/// Command line of the per-FMU packing binaries:
/// `<bin> [--fmi3] --library PATH --out FILE.fmu [--icon FILE.png] [--xml FILE]`, or
/// `<bin> --reference-table`. `--fmi3` packs the FMI 3.0 FMU (the library must be the FMI
/// 3.0 binary); `--icon` a PNG of at least 100 x 100 pixels.
pub fn cli(info: &ModelInfo) -> std::process::ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.iter().any(|a| a == "--reference-table") {
        print!("{}", doc::variable_table_markdown(info));
        return std::process::ExitCode::SUCCESS;
    }
    let version = if args.iter().any(|a| a == "--fmi3") {
        FmiVersion::V3
    } else {
        FmiVersion::V2
    };
    let value = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .map(std::path::PathBuf::from)
    };
    let (Some(library), Some(out)) = (value("--library"), value("--out")) else {
        eprintln!(
            "usage: [--fmi3] --library PATH_TO_BUILT_LIBRARY --out FILE.fmu [--icon FILE.png] [--xml FILE]"
        );
        return std::process::ExitCode::from(2);
    };
    if let Some(xml_path) = value("--xml")
        && let Err(e) = std::fs::write(&xml_path, version.model_description_xml(info))
    {
        eprintln!("cannot write {}: {e}", xml_path.display());
        return std::process::ExitCode::FAILURE;
    }
    let icon = value("--icon");
    if icon.is_none() && args.iter().any(|a| a == "--icon") {
        eprintln!("--icon needs the path of a PNG file");
        return std::process::ExitCode::from(2);
    }
    match write_fmu_for(version, info, &library, icon.as_deref(), &out) {
        Ok(()) => {
            println!(
                "wrote {} ({} {})",
                out.display(),
                info.model_name,
                info.guid()
            );
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("packing {} failed: {e}", info.model_name);
            std::process::ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Capabilities, ModelInfo, Variable, units};
    use std::io::Read;

    const VARIABLES: &[Variable] = &[Variable::real(
        &units::VOLTAGE,
        crate::Causality::Input,
        crate::Variability::Continuous,
    )
    .start(0.0)
    .named("u")];

    const INFO: ModelInfo = ModelInfo {
        capabilities: Capabilities {
            can_get_and_set_fmu_state: false,
            can_serialize_fmu_state: false,
            ..Capabilities::CO_SIMULATION
        },
        documentation: "<p>equations</p>",
        ..ModelInfo::new("Tiny", VARIABLES)
    };

    /// A folder of this test process's own, made afresh: `pack-{name}-{pid}` in the
    /// temporary folder.
    fn scratch(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("pack-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn the_fmu_holds_the_standard_layout_and_is_reproducible() {
        let dir = scratch("test");
        let binary = dir.join("libtiny.so");
        std::fs::write(&binary, b"not really a library").unwrap();
        let (first, second) = (dir.join("a.fmu"), dir.join("b.fmu"));
        write_fmu(&INFO, &binary, &first).unwrap();
        write_fmu(&INFO, &binary, &second).unwrap();
        assert_eq!(
            std::fs::read(&first).unwrap(),
            std::fs::read(&second).unwrap()
        );

        let mut archive = zip::ZipArchive::new(std::fs::File::open(&first).unwrap()).unwrap();
        let mut read = |name: &str| {
            let mut text = String::new();
            archive
                .by_name(name)
                .unwrap_or_else(|_| panic!("{name} is missing"))
                .read_to_string(&mut text)
                .unwrap();
            text
        };
        assert_eq!(
            read("modelDescription.xml"),
            xml::model_description_xml(&INFO, FmiVersion::V2)
        );
        assert_eq!(
            read(&format!(
                "binaries/{}/{}",
                platform_folder(),
                library_file_name("Tiny")
            )),
            "not really a library"
        );
        assert!(read("documentation/index.html").contains("<p>equations</p>"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// The first bytes of a PNG of `w` x `h` pixels (all the packer reads).
    fn png_header(w: u32, h: u32) -> Vec<u8> {
        let mut png = b"\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR".to_vec();
        png.extend(w.to_be_bytes());
        png.extend(h.to_be_bytes());
        png.extend([8, 6, 0, 0, 0]);
        png
    }

    #[test]
    fn the_icon_goes_where_each_standard_puts_it() {
        const TERMINALS: &[crate::Terminal] = &[crate::Terminal {
            name: "motor",
            description: "voltage in",
            members: &[("u", "u")],
        }];
        let info = ModelInfo {
            terminals: TERMINALS,
            ..INFO
        };
        let dir = scratch("icon");
        let binary = dir.join("libtiny.so");
        std::fs::write(&binary, b"not really a library").unwrap();
        let icon = dir.join("icon.png");
        std::fs::write(&icon, png_header(200, 150)).unwrap();
        let names = |version, icon: Option<&Path>| {
            let out = dir.join("a.fmu");
            write_fmu_for(version, &info, &binary, icon, &out).unwrap();
            let archive = zip::ZipArchive::new(std::fs::File::open(&out).unwrap()).unwrap();
            let mut names: Vec<String> = archive.file_names().map(String::from).collect();
            names.sort();
            names.retain(|n| !n.starts_with("binaries/"));
            names
        };
        assert_eq!(
            names(FmiVersion::V2, Some(&icon)),
            [
                "documentation/index.html",
                "model.png",
                "modelDescription.xml"
            ]
        );
        assert_eq!(
            names(FmiVersion::V3, Some(&icon)),
            [
                "documentation/index.html",
                "modelDescription.xml",
                "terminalsAndIcons/icon.png",
                "terminalsAndIcons/terminalsAndIcons.xml"
            ]
        );
        assert_eq!(
            names(FmiVersion::V2, None),
            ["documentation/index.html", "modelDescription.xml"]
        );
        let xml = terminals::terminals_and_icons_xml(&info, true);
        assert!(
            xml.contains(r#"<Terminal name="motor" matchingRule="plug""#),
            "{xml}"
        );
        assert!(xml.contains(r#"variableName="u" memberName="u" variableKind="signal""#));
        assert!(xml.contains("<Icon "));
        assert!(!terminals::terminals_and_icons_xml(&info, false).contains("<Icon "));

        let out = dir.join("b.fmu");
        std::fs::write(&icon, png_header(64, 64)).unwrap();
        let error = write_fmu_for(FmiVersion::V3, &info, &binary, Some(&icon), &out).unwrap_err();
        assert!(error.to_string().contains("64 x 64 pixels"), "{error}");
        std::fs::write(&icon, b"GIF89a").unwrap();
        let error = write_fmu_for(FmiVersion::V2, &info, &binary, Some(&icon), &out).unwrap_err();
        assert!(error.to_string().contains("not a PNG image"), "{error}");
        assert!(!out.exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn terminals_are_checked_against_the_table() {
        let with = |terminals: &'static [crate::Terminal]| ModelInfo { terminals, ..INFO }.check();
        let refused = |terminals, why: &str| {
            let error = with(terminals).unwrap_err().to_string();
            assert!(error.contains(why), "{error}");
        };
        const UNKNOWN: &[crate::Terminal] = &[crate::Terminal {
            name: "motor",
            description: "",
            members: &[("v", "v")],
        }];
        refused(UNKNOWN, "terminal motor: member v: no variable v");
        const TWICE: &[crate::Terminal] = &[
            crate::Terminal {
                name: "motor",
                description: "",
                members: &[("u", "u")],
            },
            crate::Terminal {
                name: "motor",
                description: "",
                members: &[("u", "u")],
            },
        ];
        refused(TWICE, "terminal motor: declared twice");
        const EMPTY: &[crate::Terminal] = &[crate::Terminal {
            name: "motor",
            description: "",
            members: &[],
        }];
        refused(EMPTY, "has no members");
        const SAME_MEMBER: &[crate::Terminal] = &[crate::Terminal {
            name: "motor",
            description: "",
            members: &[("u", "u"), ("u", "u")],
        }];
        refused(SAME_MEMBER, "member name u is not a plain unique name");
    }

    #[test]
    fn a_missing_library_is_named_and_leaves_the_fmu_there_untouched() {
        let dir = scratch("missing");
        let out = dir.join("a.fmu");
        std::fs::write(&out, b"the previous FMU").unwrap();
        let missing = dir.join("libmissing.so");
        let error = write_fmu(&INFO, &missing, &out).unwrap_err().to_string();
        assert!(
            error.contains("cannot read the built library") && error.contains("libmissing.so"),
            "{error}"
        );
        assert_eq!(std::fs::read(&out).unwrap(), b"the previous FMU");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
