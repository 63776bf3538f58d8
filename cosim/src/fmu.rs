//! One FMU: extracted once to a temporary directory (removed when dropped)
//! by rust-fmi's importer, which also loads the binary for each instance.

use std::io::{Cursor, Read};
use std::path::Path;

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::fmi2::{Fmi2Error, Fmi2Res};
use fmi::traits::FmiImport;

use crate::Error;
use crate::model_description::ModelDescription;

pub struct Fmu {
    /// Where it came from, for messages (`X.ssp!resources/Y.fmu` or a path).
    pub file: String,
    import: Fmi2Import,
    pub model_description: ModelDescription,
    /// The binary loaded once and kept loaded: each instance loads it again
    /// (rust-fmi's importer), which is then a reference count instead of a
    /// fresh mapping and relocation of the library in every run.
    _loaded: fmi::fmi2::binding::Fmi2Binding,
}

impl std::fmt::Debug for Fmu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fmu")
            .field("file", &self.file)
            .field("model_identifier", &self.model_description.model_identifier)
            .finish_non_exhaustive()
    }
}

impl Fmu {
    /// Extract an FMU given as the bytes of its archive.
    pub fn from_bytes(component: &str, file: &str, bytes: Vec<u8>) -> Result<Fmu, Error> {
        check_archive(&bytes).map_err(|reason| Error::Load {
            component: component.to_owned(),
            file: file.to_owned(),
            reason,
        })?;
        let import: Fmi2Import = fmi::import::new(Cursor::new(bytes)).map_err(|e| Error::Load {
            component: component.to_owned(),
            file: file.to_owned(),
            reason: e.to_string(),
        })?;
        let xml = std::fs::read_to_string(import.archive_path().join("modelDescription.xml"))
            .map_err(|e| Error::Load {
                component: component.to_owned(),
                file: file.to_owned(),
                reason: e.to_string(),
            })?;
        let model_description = ModelDescription::parse(&xml, file)?;
        let loaded = import
            .binding(&model_description.model_identifier)
            .map_err(|e| Error::Load {
                component: component.to_owned(),
                file: file.to_owned(),
                reason: e.to_string(),
            })?;
        Ok(Fmu {
            file: file.to_owned(),
            import,
            model_description,
            _loaded: loaded,
        })
    }

    pub fn from_path(component: &str, path: &Path) -> Result<Fmu, Error> {
        let bytes = std::fs::read(path).map_err(|_| Error::MissingFmu {
            component: component.to_owned(),
            fmu: path.display().to_string(),
        })?;
        Fmu::from_bytes(component, &path.display().to_string(), bytes)
    }

    /// A new Co-Simulation instance (not visible, logging off, as fmpy does).
    pub fn instantiate(&self, name: &str) -> Result<Instance, Error> {
        let inner = self
            .import
            .instantiate_cs(name, false, false)
            .map_err(|e| Error::Fmi {
                component: name.to_owned(),
                call: "fmi2Instantiate".into(),
                status: e.to_string(),
                messages: crate::log::of_instance(name),
            })?;
        Ok(Instance {
            name: name.to_owned(),
            inner,
        })
    }
}

/// The most an FMU may expand to when extracted (the project's expand to about 3 MB).
pub const MAX_EXTRACTED_BYTES: u64 = 1 << 30;

/// Refuses an FMU archive before it is extracted: not a zip, an entry whose name would land
/// outside the extraction folder (`../x`, `/x`, `C:x`), or entries that expand to more than
/// [`MAX_EXTRACTED_BYTES`] in all. Each entry is decompressed here through a limit (and
/// discarded), as the sizes an archive declares may lie.
fn check_archive(bytes: &[u8]) -> Result<(), String> {
    let mut zip =
        zip::ZipArchive::new(Cursor::new(bytes)).map_err(|e| format!("not a zip archive: {e}"))?;
    let too_large = |size: u64| {
        format!(
            "its entries expand to {}, larger than the {} this master extracts",
            crate::format_size(size),
            crate::format_size(MAX_EXTRACTED_BYTES)
        )
    };
    let mut declared: u64 = 0;
    for i in 0..zip.len() {
        let entry = zip.by_index_raw(i).map_err(|e| e.to_string())?;
        let name = entry.name();
        let absolute = name.starts_with(['/', '\\']) || name.get(1..2) == Some(":");
        if absolute || entry.enclosed_name().is_none() {
            return Err(format!(
                "the entry {:?} lies outside the FMU's folder",
                entry.name()
            ));
        }
        declared = declared.saturating_add(entry.size());
    }
    if declared > MAX_EXTRACTED_BYTES {
        return Err(too_large(declared));
    }
    let mut extracted: u64 = 0;
    for i in 0..zip.len() {
        let entry = zip.by_index(i).map_err(|e| e.to_string())?;
        let (name, size) = (entry.name().to_owned(), entry.size());
        let read = std::io::copy(&mut entry.take(size + 1), &mut std::io::sink())
            .map_err(|e| format!("{name}: {e}"))?;
        if read > size {
            return Err(format!(
                "the entry {name:?} expands to more than it declares"
            ));
        }
        extracted += read;
        if extracted > MAX_EXTRACTED_BYTES {
            return Err(too_large(extracted));
        }
    }
    Ok(())
}

/// An instance whose failed calls become [`Error::Fmi`] with its messages.
pub struct Instance {
    pub name: String,
    inner: InstanceCS,
}

/// Methods that make the importer's call of the same name and turn its status into
/// an [`Error`] naming the FMI function.
macro_rules! checked_calls {
    ($( $(#[$meta:meta])* $name:ident($($arg:ident: $ty:ty),*) = $call:literal; )*) => {
        $(
            $(#[$meta])*
            pub fn $name(&mut self, $($arg: $ty),*) -> Result<(), Error> {
                let r = Common::$name(&mut self.inner, $($arg),*);
                self.check($call, r)
            }
        )*
    };
}

impl Instance {
    #[inline]
    fn check(&self, call: &str, result: Result<Fmi2Res, Fmi2Error>) -> Result<(), Error> {
        match result {
            Ok(_) => Ok(()),
            Err(e) => Err(self.failed(call, e)),
        }
    }

    #[cold]
    fn failed(&self, call: &str, e: Fmi2Error) -> Error {
        Error::Fmi {
            component: self.name.clone(),
            call: call.to_owned(),
            status: status_name(e),
            messages: crate::log::of_instance(&self.name),
        }
    }

    pub fn set_debug_logging(&mut self, categories: &[&str]) -> Result<(), Error> {
        let r = Common::set_debug_logging(&mut self.inner, true, categories);
        self.check("fmi2SetDebugLogging", r)
    }

    /// fmi2SetupExperiment without tolerance and stop time, as fmpy calls it.
    pub fn setup_experiment(&mut self, start_time: f64) -> Result<(), Error> {
        let r = Common::setup_experiment(&mut self.inner, None, start_time, None);
        self.check("fmi2SetupExperiment", r)
    }

    checked_calls! {
        enter_initialization_mode() = "fmi2EnterInitializationMode";
        exit_initialization_mode() = "fmi2ExitInitializationMode";
        /// fmi2Reset: back to the Instantiated state, every variable at its start value.
        reset() = "fmi2Reset";
        terminate() = "fmi2Terminate";
        get_real(vrs: &[u32], out: &mut [f64]) = "fmi2GetReal";
        set_real(vrs: &[u32], values: &[f64]) = "fmi2SetReal";
        get_integer(vrs: &[u32], out: &mut [i32]) = "fmi2GetInteger";
        set_integer(vrs: &[u32], values: &[i32]) = "fmi2SetInteger";
        /// Booleans as fmi2Boolean (0 or 1).
        get_boolean(vrs: &[u32], out: &mut [i32]) = "fmi2GetBoolean";
        set_boolean(vrs: &[u32], values: &[i32]) = "fmi2SetBoolean";
    }

    /// fmi2DoStep with noSetFMUStatePriorToCurrentPoint = true, as fmpy calls it.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), Error> {
        match CoSimulation::do_step(&self.inner, t, h, true) {
            Ok(_) => Ok(()),
            Err(e) => Err(Error::StepRefused {
                component: self.name.clone(),
                time: t,
                step: h,
                status: status_name(e),
                messages: crate::log::of_instance(&self.name),
            }),
        }
    }
}

fn status_name(e: Fmi2Error) -> String {
    match e {
        Fmi2Error::Discard => "fmi2Discard".into(),
        Fmi2Error::Error => "fmi2Error".into(),
        Fmi2Error::Fatal => "fmi2Fatal".into(),
        other => other.to_string(),
    }
}
