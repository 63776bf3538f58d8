//! Packing a `.fmu`: a zip archive with the XML, the binary and the documentation.

use std::io::Write;
use std::path::Path;

use crate::{ModelInfo, doc, xml, xml3};

/// The standard an FMU is packed for: its XML and its platform folder names differ.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FmiVersion {
    V2,
    V3,
}

impl FmiVersion {
    /// The modelDescription.xml of `info` for this standard.
    pub fn model_description_xml(self, info: &ModelInfo) -> String {
        match self {
            FmiVersion::V2 => xml::model_description_xml(info),
            FmiVersion::V3 => xml3::model_description_xml(info),
        }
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
    write_fmu_for(FmiVersion::V2, info, binary, out)
}

/// Writes `out` as the FMU of `info` for `version` (its XML and platform folder).
pub fn write_fmu_for(
    version: FmiVersion,
    info: &ModelInfo,
    binary: &Path,
    out: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    info.check()?;
    // Read before `out` is created: a missing library leaves the FMU there untouched.
    let bytes = std::fs::read(binary)
        .map_err(|e| format!("cannot read the built library {}: {e}", binary.display()))?;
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
    zip.finish()?;
    Ok(())
}

/// Command line of the per-FMU packing binaries:
/// `<bin> [--fmi3] --library PATH --out FILE.fmu [--xml FILE]`, or `<bin> --reference-table`.
/// `--fmi3` packs the FMI 3.0 FMU (the library must be the FMI 3.0 binary).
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
        eprintln!("usage: [--fmi3] --library PATH_TO_BUILT_LIBRARY --out FILE.fmu [--xml FILE]");
        return std::process::ExitCode::from(2);
    };
    if let Some(xml_path) = value("--xml")
        && let Err(e) = std::fs::write(&xml_path, version.model_description_xml(info))
    {
        eprintln!("cannot write {}: {e}", xml_path.display());
        return std::process::ExitCode::FAILURE;
    }
    match write_fmu_for(version, info, &library, &out) {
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
    use crate::{Capabilities, DefaultExperiment, ModelInfo, Variable, units};
    use std::io::Read;

    const VARIABLES: &[Variable] = &[Variable::real(
        &units::VOLTAGE,
        crate::Causality::Input,
        crate::Variability::Continuous,
    )
    .start(0.0)
    .named("u")];

    const INFO: ModelInfo = ModelInfo {
        model_name: "Tiny",
        model_identifier: "Tiny",
        description: "",
        version: "1",
        variables: VARIABLES,
        default_experiment: DefaultExperiment {
            start_time: 0.0,
            stop_time: 1.0,
            tolerance: None,
            step_size: 0.1,
        },
        capabilities: Capabilities {
            model_exchange: false,
            can_handle_variable_communication_step_size: true,
            can_get_and_set_fmu_state: false,
            can_serialize_fmu_state: false,
            provides_directional_derivative: false,
        },
        documentation: "<p>equations</p>",
    };

    #[test]
    fn the_fmu_holds_the_standard_layout_and_is_reproducible() {
        let dir = std::env::temp_dir().join(format!("pack-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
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
            xml::model_description_xml(&INFO)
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

    #[test]
    fn a_missing_library_is_named_and_leaves_the_fmu_there_untouched() {
        let dir = std::env::temp_dir().join(format!("pack-missing-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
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
