//! Messages to the host's logger, formatted in Rust, independent of the FMI version.

use std::cell::Cell;

use model_description::LOG_CATEGORIES;

/// The status of a call, as every FMI version knows it (each front end maps
/// it to its own C enum).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Status {
    Ok,
    Warning,
    Discard,
    Error,
    Fatal,
}

/// A log category, declared in the order of [`LOG_CATEGORIES`]: its
/// discriminant is its index there.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Category {
    StatusWarning,
    StatusDiscard,
    StatusError,
    StatusFatal,
    Calls,
    Events,
}

impl Category {
    fn for_status(status: Status) -> Category {
        match status {
            Status::Warning => Category::StatusWarning,
            Status::Discard => Category::StatusDiscard,
            Status::Fatal => Category::StatusFatal,
            _ => Category::StatusError,
        }
    }

    pub fn name(self) -> &'static str {
        LOG_CATEGORIES[self as usize].name
    }
}

/// Where a front end delivers messages: the host's logger callback.
pub trait LogSink {
    /// Delivers one complete message (the core has decided that it is sent).
    fn emit(&self, status: Status, category: Category, message: &str);
}

/// A sink that drops every message (a host without a logger).
pub struct NoSink;

impl LogSink for NoSink {
    fn emit(&self, _: Status, _: Category, _: &str) {}
}

/// The logger of one instance: the front end's sink and which categories are on.
pub struct Logger {
    sink: Box<dyn LogSink>,
    enabled: [bool; LOG_CATEGORIES.len()],
    /// Set when a warning is issued, so the call can return a warning status.
    warned: Cell<bool>,
}

impl Logger {
    pub fn new(sink: Box<dyn LogSink>, logging_on: bool) -> Self {
        Logger {
            sink,
            enabled: [logging_on; LOG_CATEGORIES.len()],
            warned: Cell::new(false),
        }
    }

    #[inline]
    pub fn is_enabled(&self, category: Category) -> bool {
        self.enabled[category as usize]
    }

    /// SetDebugLogging: all categories (none named) or the named ones.
    pub fn set_categories(&mut self, on: bool, names: &[&str]) -> Result<(), String> {
        let mut indices = Vec::with_capacity(names.len());
        for name in names {
            match LOG_CATEGORIES.iter().position(|c| c.name == *name) {
                Some(i) => indices.push(i),
                None => {
                    let known: Vec<&str> = LOG_CATEGORIES.iter().map(|c| c.name).collect();
                    return Err(format!(
                        "unknown log category \"{name}\" (known: {})",
                        known.join(", ")
                    ));
                }
            }
        }
        if indices.is_empty() {
            self.enabled = [on; LOG_CATEGORIES.len()];
        } else {
            for i in indices {
                self.enabled[i] = on;
            }
        }
        Ok(())
    }

    /// Sends `message` under `category` with `status`, if the category is on.
    /// The message of a call that returns anything but OK is always sent,
    /// whatever the debug-logging settings: FMI 2.0 (2.1.3) says the logger was
    /// called whenever a function returns fmi2Warning or fmi2Error, and a
    /// discard or a failure never goes unexplained either. FMI 3.0 (2.2.4) asks
    /// for the same message "respecting the current logging settings"; one
    /// policy serves both, since a master that turned logging off still needs
    /// the reason of a status that is not OK.
    pub fn log(&self, status: Status, category: Category, message: &str) {
        let always = status != Status::Ok;
        if always || self.is_enabled(category) {
            self.sink.emit(status, category, message);
        }
    }

    /// Logs a status message in the category that belongs to the status.
    pub fn status(&self, status: Status, message: &str) {
        self.log(status, Category::for_status(status), message);
    }

    /// Logs a warning; the call in progress then returns a warning status.
    pub fn warning(&self, message: &str) {
        self.warned.set(true);
        self.status(Status::Warning, message);
    }

    /// Whether a warning was issued since the last call, and resets the flag.
    pub fn take_warning(&self) -> bool {
        self.warned.replace(false)
    }

    pub fn error(&self, message: &str) {
        self.status(Status::Error, message);
    }

    pub fn event(&self, message: &str) {
        self.log(Status::Ok, Category::Events, message);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each category is named by its own entry of the table: the order of the
    /// enum and of LOG_CATEGORIES agree.
    #[test]
    fn categories_name_their_own_entries() {
        let categories = [
            (Category::StatusWarning, "StatusWarning"),
            (Category::StatusDiscard, "StatusDiscard"),
            (Category::StatusError, "StatusError"),
            (Category::StatusFatal, "StatusFatal"),
            (Category::Calls, "Calls"),
            (Category::Events, "Events"),
        ];
        assert_eq!(categories.len(), LOG_CATEGORIES.len());
        for (category, variant) in categories {
            assert_eq!(category.name(), format!("log{variant}"));
            assert_eq!(format!("{category:?}"), variant);
        }
    }
}
