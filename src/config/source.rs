//! Reading a config: includes (nested, cycle-checked), key-by-key merging of the TOML tables,
//! and the record of which file set which key (so errors name the right file).

use std::collections::BTreeMap;
use std::io;
use std::path::{Component, Path, PathBuf};

use serde::Deserialize;
use toml::{Table, Value};

use super::ConfigError;
use super::embedded;

/// Largest config file read, bytes (a config is a few kB; this refuses a wrong file, such as
/// a log or a device, before it is parsed).
pub const MAX_CONFIG_BYTES: u64 = 1024 * 1024;
/// Deepest chain of `include`s followed (the top-level file is depth 0).
pub const MAX_INCLUDE_DEPTH: usize = 16;

/// Reads a config file from the file system: regular files only (a FIFO, a device or a
/// directory is refused without opening it, so nothing blocks), at most
/// [`MAX_CONFIG_BYTES`], UTF-8.
///
/// # Errors
/// What the file system says, or `InvalidInput` for a file that is not regular or too large.
pub fn read_config_file(path: &Path) -> io::Result<String> {
    use std::io::Read as _;
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("not a regular file (a {})", file_type_name(&meta)),
        ));
    }
    if meta.len() > MAX_CONFIG_BYTES {
        return Err(too_large(meta.len()));
    }
    // O_NONBLOCK: if the path was swapped for a FIFO after the check, the open does not block.
    let file = {
        use std::os::unix::fs::OpenOptionsExt as _;
        std::fs::OpenOptions::new()
            .read(true)
            .custom_flags(libc::O_NONBLOCK)
            .open(path)?
    };
    if !file.metadata()?.is_file() {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "not a regular file",
        ));
    }
    let mut text = String::new();
    file.take(MAX_CONFIG_BYTES + 1).read_to_string(&mut text)?;
    if text.len() as u64 > MAX_CONFIG_BYTES {
        return Err(too_large(text.len() as u64));
    }
    Ok(text)
}

fn too_large(bytes: u64) -> io::Error {
    io::Error::new(
        io::ErrorKind::InvalidInput,
        format!("{bytes} bytes: larger than the {MAX_CONFIG_BYTES}-byte limit for a config file"),
    )
}

fn file_type_name(meta: &std::fs::Metadata) -> &'static str {
    use std::os::unix::fs::FileTypeExt as _;
    let t = meta.file_type();
    if t.is_dir() {
        "directory"
    } else if t.is_fifo() {
        "FIFO"
    } else if t.is_socket() {
        "socket"
    } else if t.is_char_device() {
        "character device"
    } else if t.is_block_device() {
        "block device"
    } else {
        "special file"
    }
}

/// Finds and reads the files named by `include = "..."`.
pub trait IncludeResolver {
    /// Name of the file that `include` refers to from the file named `from` (for example
    /// `config/paper.toml` for `include = "paper.toml"` in `config/sim.toml`).
    fn locate(&self, from: &str, include: &str) -> String;
    /// Reads the file named `name` (as returned by [`locate`](Self::locate)).
    fn read(&self, name: &str) -> io::Result<String>;
    /// What identifies a file for cycle detection (default: its name).
    fn identity(&self, name: &str) -> String {
        name.to_owned()
    }
}

/// Includes are paths on the file system, relative to the directory of the including file.
#[derive(Debug, Clone, Copy, Default)]
pub struct FsResolver;

impl IncludeResolver for FsResolver {
    fn locate(&self, from: &str, include: &str) -> String {
        let base = Path::new(from).parent().unwrap_or(Path::new(""));
        normalize(&base.join(include)).display().to_string()
    }
    fn read(&self, name: &str) -> io::Result<String> {
        read_config_file(Path::new(name))
    }
    fn identity(&self, name: &str) -> String {
        std::fs::canonicalize(name)
            .map(|p| p.display().to_string())
            .unwrap_or_else(|_| name.to_owned())
    }
}

/// Includes are the embedded files ([`embedded`]), by file name.
#[derive(Debug, Clone, Copy, Default)]
pub struct EmbeddedResolver;

impl IncludeResolver for EmbeddedResolver {
    fn locate(&self, _from: &str, include: &str) -> String {
        format!("{}{include}", embedded::PREFIX)
    }
    fn read(&self, name: &str) -> io::Result<String> {
        name.strip_prefix(embedded::PREFIX)
            .and_then(embedded::get)
            .map(str::to_owned)
            .ok_or_else(|| io::Error::new(io::ErrorKind::NotFound, "no such embedded file"))
    }
}

/// Lexical normalisation: drops `.` and folds `dir/..` (no file-system access).
fn normalize(p: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                if matches!(out.components().next_back(), Some(Component::Normal(_))) {
                    out.pop();
                } else {
                    out.push("..");
                }
            }
            other => out.push(other),
        }
    }
    out
}

/// Which file set each key path (`waveform`, `waveform.amplitude_v`, ...).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Provenance {
    root: String,
    by_key: BTreeMap<String, String>,
    files: Vec<String>,
    names: Vec<String>,
}

impl Provenance {
    /// The top-level file.
    pub fn root(&self) -> &str {
        &self.root
    }

    /// Every file read (the top-level file and its includes), as the resolver identifies
    /// them (canonical paths on the file system).
    pub fn files(&self) -> &[String] {
        &self.files
    }

    /// Every file read, in the same order as [`files`](Self::files) (the top-level file
    /// first), named as in messages: paths as given, `<embedded>/…` for embedded files.
    pub fn file_names(&self) -> &[String] {
        &self.names
    }

    /// The file that set `key` (or its nearest enclosing table), else the top-level file.
    /// Array indices (`directions_rad[1]`) are ignored.
    pub fn file_of(&self, key: &str) -> &str {
        let mut k = key.split('[').next().unwrap_or(key);
        loop {
            if let Some(f) = self.by_key.get(k) {
                return f;
            }
            match k.rfind('.') {
                Some(i) => k = &k[..i],
                None => return &self.root,
            }
        }
    }

    fn record(&mut self, table: &Table, prefix: &str, file: &str) {
        for (k, v) in table {
            let path = join(prefix, k);
            if let Value::Table(t) = v {
                self.record(t, &path, file);
            }
            self.by_key.insert(path, file.to_owned());
        }
    }

    pub(crate) fn set(&mut self, key: &str, file: String) {
        self.by_key.insert(key.to_owned(), file);
    }
}

/// `a.b`, or `b` when `a` is empty.
pub(crate) fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_owned()
    } else {
        format!("{prefix}.{key}")
    }
}

/// Merges `over` into `base` key by key: tables merge recursively, anything else in `over`
/// replaces the value in `base` (arrays are replaced, not appended).
pub fn merge(base: &mut Table, over: Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(Value::Table(b)), Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// Parses `text` (named `name`), resolves its includes and returns the merged table with the
/// provenance of every key.
pub fn load_merged(
    text: &str,
    name: &str,
    resolver: &dyn IncludeResolver,
) -> Result<(Table, Provenance), ConfigError> {
    let mut prov = Provenance {
        root: name.to_owned(),
        by_key: BTreeMap::new(),
        files: Vec::new(),
        names: Vec::new(),
    };
    let mut stack = Vec::new();
    let table = load_tree(text, name, resolver, &mut stack, &mut prov)?;
    Ok((table, prov))
}

fn load_tree(
    text: &str,
    name: &str,
    resolver: &dyn IncludeResolver,
    stack: &mut Vec<(String, String)>,
    prov: &mut Provenance,
) -> Result<Table, ConfigError> {
    let mut table: Table = toml::from_str(text).map_err(|e| ConfigError::Syntax {
        file: name.to_owned(),
        message: e.to_string().trim_end().to_owned(),
    })?;
    let identity = resolver.identity(name);
    prov.files.push(identity.clone());
    prov.names.push(name.to_owned());
    stack.push((identity, name.to_owned()));
    let merged = match table.remove("include") {
        None => {
            prov.record(&table, "", name);
            table
        }
        Some(Value::String(include)) => {
            if stack.len() > MAX_INCLUDE_DEPTH {
                return Err(ConfigError::IncludeDepth {
                    file: name.to_owned(),
                    include,
                    max_depth: MAX_INCLUDE_DEPTH,
                });
            }
            let target = resolver.locate(name, &include);
            let id = resolver.identity(&target);
            if stack.iter().any(|(i, _)| *i == id) {
                let mut chain: Vec<String> = stack.iter().map(|(_, n)| n.clone()).collect();
                chain.push(target);
                return Err(ConfigError::IncludeCycle {
                    file: name.to_owned(),
                    include,
                    chain,
                });
            }
            let text = resolver
                .read(&target)
                .map_err(|source| ConfigError::IncludeRead {
                    file: name.to_owned(),
                    include: include.clone(),
                    resolved: target.clone(),
                    source,
                })?;
            let mut base = load_tree(&text, &target, resolver, stack, prov)?;
            prov.record(&table, "", name);
            merge(&mut base, table);
            base
        }
        Some(other) => {
            return Err(ConfigError::Type {
                file: name.to_owned(),
                key: "include".to_owned(),
                message: format!(
                    "must be a string (a path relative to this file), not {}",
                    other.type_str()
                ),
            });
        }
    };
    stack.pop();
    Ok(merged)
}

/// The field names that the derived `Deserialize` of struct `T` accepts (serde passes them to
/// `deserialize_struct`; this deserializer records them and stops).
pub fn fields_of<T: for<'de> Deserialize<'de>>() -> &'static [&'static str] {
    let mut fields = None;
    let _ = T::deserialize(FieldsProbe(&mut fields));
    fields.unwrap_or(&[])
}

struct FieldsProbe<'a>(&'a mut Option<&'static [&'static str]>);

impl<'de> serde::Deserializer<'de> for FieldsProbe<'_> {
    type Error = serde::de::value::Error;

    fn deserialize_any<V: serde::de::Visitor<'de>>(self, _: V) -> Result<V::Value, Self::Error> {
        Err(serde::de::Error::custom("field probe"))
    }

    fn deserialize_struct<V: serde::de::Visitor<'de>>(
        self,
        _name: &'static str,
        fields: &'static [&'static str],
        _visitor: V,
    ) -> Result<V::Value, Self::Error> {
        *self.0 = Some(fields);
        Err(serde::de::Error::custom("field probe"))
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf
        option unit unit_struct newtype_struct seq tuple tuple_struct map enum identifier
        ignored_any
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merge_is_key_by_key() {
        let mut base: Table = toml::from_str("[a]\nx = 1\ny = 2\n[b]\nz = [1, 2]\n").unwrap();
        let over: Table = toml::from_str("[a]\ny = 3\n[b]\nz = [4]\n[c]\nw = 1\n").unwrap();
        merge(&mut base, over);
        let want: Table = toml::from_str("[a]\nx = 1\ny = 3\n[b]\nz = [4]\n[c]\nw = 1\n").unwrap();
        assert_eq!(base, want);
    }

    #[test]
    fn normalize_folds_dots() {
        assert_eq!(
            normalize(Path::new("a/./b/../c.toml")),
            PathBuf::from("a/c.toml")
        );
        assert_eq!(
            normalize(Path::new("../c.toml")),
            PathBuf::from("../c.toml")
        );
    }

    #[test]
    fn field_probe_lists_fields() {
        #[derive(Deserialize)]
        #[allow(dead_code)]
        struct S {
            a: u8,
            #[serde(rename = "loop")]
            b: u8,
        }
        assert_eq!(fields_of::<S>(), &["a", "loop"]);
    }
}
