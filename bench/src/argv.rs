//! Typed stage arguments back to the command line: [`ToArgv`] prints a subcommand's parsed
//! arguments as the `glassgrasp` command line that parses to the same value, so a stage the
//! benchmark runs in-process is recorded as the command a user types to rerun it by hand.
use std::fmt::Display;
use std::path::Path;

/// The arguments of a subcommand as its command line (without the program name). Parsing the
/// line with [`crate::Cli`] gives back an equal value (the tests of [`crate::job::StageCall`]
/// check this for every stage command).
pub trait ToArgv {
    /// The command line, subcommand words first.
    fn to_argv(&self) -> Vec<String>;
}

/// Builds a command line option by option; options at their default are left out by the
/// caller passing `None`, `false` or an empty list.
#[derive(Debug, Clone, Default)]
pub struct Argv(Vec<String>);

impl Argv {
    /// A line starting with the subcommand `words` (e.g. `["twin", "run"]`).
    pub fn new(words: &[&str]) -> Self {
        Argv(words.iter().map(|w| w.to_string()).collect())
    }
    /// `--flag value`.
    pub fn value(mut self, flag: &str, value: impl Display) -> Self {
        self.0.push(flag.to_string());
        self.0.push(value.to_string());
        self
    }
    /// `--flag path` (a path that is not UTF-8 is written lossily: the line is a record).
    pub fn path(self, flag: &str, path: &Path) -> Self {
        let p = path.to_string_lossy().into_owned();
        self.value(flag, p)
    }
    /// `--flag value` when there is a value.
    pub fn some(self, flag: &str, value: Option<impl Display>) -> Self {
        match value {
            Some(v) => self.value(flag, v),
            None => self,
        }
    }
    /// `--flag path` when there is a path.
    pub fn some_path(self, flag: &str, path: Option<&Path>) -> Self {
        match path {
            Some(p) => self.path(flag, p),
            None => self,
        }
    }
    /// `--flag` when `on`.
    pub fn flag(mut self, flag: &str, on: bool) -> Self {
        if on {
            self.0.push(flag.to_string());
        }
        self
    }
    /// `--flag a,b,c` (a comma-delimited list) unless the list is empty.
    pub fn list<T: Display>(self, flag: &str, values: &[T]) -> Self {
        if values.is_empty() {
            return self;
        }
        let joined = values.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(",");
        self.value(flag, joined)
    }
    /// `--flag p1 p2 …` (a multi-value option) unless the list is empty.
    pub fn paths(mut self, flag: &str, paths: &[std::path::PathBuf]) -> Self {
        if paths.is_empty() {
            return self;
        }
        self.0.push(flag.to_string());
        self.0.extend(paths.iter().map(|p| p.to_string_lossy().into_owned()));
        self
    }
    /// `--flag name` with the command-line name of a [`clap::ValueEnum`] value.
    pub fn choice<T: clap::ValueEnum>(self, flag: &str, value: &T) -> Self {
        let name = value.to_possible_value().map(|v| v.get_name().to_string()).unwrap_or_default();
        self.value(flag, name)
    }
    /// The finished line.
    pub fn done(self) -> Vec<String> {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_at_their_default_are_left_out() {
        let line = Argv::new(&["twin", "run"])
            .value("--a", 1)
            .some("--b", None::<u32>)
            .some("--c", Some(2.5))
            .flag("--d", false)
            .flag("--e", true)
            .list("--f", &[1, 2])
            .list::<u8>("--g", &[])
            .paths("--h", &["x".into(), "y".into()])
            .some_path("--i", Some(Path::new("/p q")))
            .done();
        assert_eq!(line, ["twin", "run", "--a", "1", "--c", "2.5", "--e", "--f", "1,2", "--h", "x", "y", "--i", "/p q"]);
    }
}
