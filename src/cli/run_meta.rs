//! What `precess run` records about itself in the MCAP file (SPEC §11): the `run` metadata
//! record and the source TOML files as attachments.

use std::collections::BTreeMap;

use precess::backend::BackendKind;
use precess::config::{Config, embedded, read_config_file};
use precess::log::LogAttachment;
use sha2::{Digest, Sha256};

/// Name of the MCAP metadata record describing the run.
pub const RUN_METADATA_NAME: &str = "run";

/// The git revision the binary was built from (`build.rs`), if it was built from a git
/// checkout.
pub fn git_revision() -> Option<&'static str> {
    option_env!("PRECESS_GIT_REVISION").filter(|r| !r.is_empty())
}

/// The host name, or `unknown`.
fn host_name() -> String {
    nix::unistd::gethostname()
        .ok()
        .and_then(|h| h.into_string().ok())
        .unwrap_or_else(|| "unknown".to_owned())
}

/// SHA-256 (hex) of the validated configuration as TOML: two runs with the same hash ran
/// the same configuration, whatever files and includes it came from.
pub fn config_sha256(validated_toml: &str) -> String {
    Sha256::digest(validated_toml.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The facts of a run that go into the `run` record.
pub struct RunFacts<'a> {
    /// The validated config as TOML (hashed).
    pub validated_toml: &'a str,
    /// Where the config came from (`config/sim.toml`, `embedded config/sim.toml`).
    pub config_name: &'a str,
    /// The configuration.
    pub config: &'a Config,
    /// `--arm` given.
    pub arm: bool,
    /// Virtual time.
    pub virtual_time: bool,
    /// What the real-time set-up obtained, in words.
    pub realtime: String,
    /// The live view's URL, if serving.
    pub live_url: Option<String>,
}

/// The `run` metadata record: precess version, git revision, host name, armed or not,
/// real-time settings obtained, config hash, and how it was started.
pub fn run_metadata(f: &RunFacts<'_>) -> BTreeMap<String, String> {
    let armed = f.arm && f.config.backend.kind != BackendKind::Sim;
    let mut m = BTreeMap::new();
    let mut put = |k: &str, v: String| {
        m.insert(k.to_owned(), v);
    };
    put("precess_version", env!("CARGO_PKG_VERSION").to_owned());
    put(
        "git_revision",
        git_revision()
            .unwrap_or("unknown (not built from git)")
            .to_owned(),
    );
    put("host", host_name());
    put("backend", f.config.backend.kind.as_str().to_owned());
    put("armed", armed.to_string());
    put("virtual_time", f.virtual_time.to_string());
    put("realtime", f.realtime.clone());
    put("config", f.config_name.to_owned());
    put("config_sha256", config_sha256(f.validated_toml));
    put(
        "command_line",
        std::env::args().collect::<Vec<_>>().join(" "),
    );
    if let Some(url) = &f.live_url {
        put("live", url.clone());
    }
    m
}

/// The source TOML files of the configuration (the file given and its includes, as
/// written), as attachments with media type `application/toml`. Files that cannot be read
/// again are skipped (the validated config is in the `config` record anyway).
pub fn source_attachments(config: &Config) -> Vec<LogAttachment> {
    config
        .provenance
        .file_names()
        .iter()
        .filter_map(|name| {
            let text = match name.strip_prefix(embedded::PREFIX) {
                Some(file) => embedded::get(file).map(str::to_owned),
                None => read_config_file(std::path::Path::new(name)).ok(),
            }?;
            Some(LogAttachment {
                name: name.to_owned(),
                media_type: "application/toml".to_owned(),
                data: text.into_bytes(),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hash_and_embedded_sources() {
        assert_eq!(
            config_sha256(""),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
        let cfg = Config::load_embedded_default().unwrap();
        let files: Vec<String> = source_attachments(&cfg)
            .into_iter()
            .map(|a| a.name)
            .collect();
        assert_eq!(files, ["<embedded>/sim.toml", "<embedded>/paper.toml"]);
    }
}
