//! The embedded default corpus, generated once into a cache folder keyed by
//! generator version and seed.

use super::{Corpus, CorpusConfig, GENERATOR_VERSION, generate};
use crate::error::Result;
use std::path::PathBuf;

/// `$FACEPEM_CACHE`, else `$XDG_CACHE_HOME/facepem`, else `~/.cache/facepem`.
pub fn cache_root() -> PathBuf {
    let env = |k: &str| {
        std::env::var_os(k)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    env("FACEPEM_CACHE")
        .or_else(|| env("XDG_CACHE_HOME").map(|p| p.join("facepem")))
        .or_else(|| env("HOME").map(|p| p.join(".cache").join("facepem")))
        .unwrap_or_else(|| PathBuf::from(".facepem-cache"))
}

/// The default corpus (seed 1), generating it on first use.
pub fn default_corpus() -> Result<Corpus> {
    default_corpus_with(&|_| {})
}

/// [`default_corpus`], calling `on_generate` with the folder before a
/// first-use generation starts (a front end says why the first run is slow).
pub fn default_corpus_with(on_generate: &dyn Fn(&std::path::Path)) -> Result<Corpus> {
    // One generation at a time within a process; other processes are handled by the rename.
    static ONE: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _guard = ONE.lock().unwrap_or_else(|e| e.into_inner());
    // Runs killed outright (SIGKILL, power loss) leave temporaries behind.
    crate::output::remove_stale_temporaries(&cache_root());
    let config = CorpusConfig::default();
    let dir = cache_root().join(format!("corpus-v{GENERATOR_VERSION}-seed{}", config.seed));
    if dir.join("corpus.json").exists() {
        return Corpus::load(&dir);
    }
    std::fs::create_dir_all(cache_root()).map_err(|e| crate::Error::Io {
        path: cache_root(),
        source: e,
    })?;
    on_generate(&dir);
    match generate(&config, &dir, &|_, _| {}) {
        Ok(c) => Ok(c),
        // Another process may have finished it first.
        Err(_) if dir.join("corpus.json").exists() => Corpus::load(&dir),
        Err(e) => Err(e),
    }
}
