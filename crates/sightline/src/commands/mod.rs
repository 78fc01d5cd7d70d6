//! One module per subcommand.

pub mod bench;
pub mod calibrate;
pub mod cloud;
pub mod eval;
pub mod info;
pub mod labware;
pub mod plane;
pub mod serve;
pub mod sheet;
pub mod sim;
pub mod teach_object;

/// A config file (TOML) read into `T`, or `T`'s defaults when none is given.
pub fn read_toml<T: serde::de::DeserializeOwned + Default>(path: Option<&std::path::Path>) -> anyhow::Result<T> {
    use anyhow::Context;
    match path {
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))?;
            toml::from_str(&text).with_context(|| format!("{}", path.display()))
        }
        None => Ok(T::default()),
    }
}
