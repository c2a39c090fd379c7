//! The standard library, embedded in the binary. This is the one place that knows which
//! library modules exist; everything else asks here.

/// (module name, source text) of every library module.
pub const MODULES: &[(&str, &str)] = &[("core", include_str!("../../stdlib/core.blk"))];

/// The source of a library module.
pub fn module(name: &str) -> Option<&'static str> {
    MODULES
        .iter()
        .find(|(module, _)| *module == name)
        .map(|(_, text)| *text)
}

/// The names of every module.
pub fn module_names() -> impl Iterator<Item = &'static str> {
    MODULES.iter().map(|(name, _)| *name)
}
