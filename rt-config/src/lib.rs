//! The configuration of a ravs cell: one TOML file (rates, image size, CPU affinity and
//! real-time priority per process, service names, camera source and intrinsics, vision
//! parameters, the robot's DH table and limits, servo gains, the bus), typed with serde,
//! unknown keys refused, every value checked with an error that names the file, the key and
//! the allowed range. Profiles ship under `rt-config/profiles/`.

#![warn(missing_docs)]
#[macro_use]
mod cell;
mod camera;
mod error;
pub mod validate;

pub use camera::*;
pub use cell::*;
pub use error::ConfigError;

use std::path::Path;

/// The built-in default profile (the demo cell: synthetic camera, mock bus).
pub const DEMO: &str = include_str!("../profiles/demo.toml");
/// The KR 16-2 cell profile.
pub const KR16: &str = include_str!("../profiles/kr16.toml");

/// Parses and validates a configuration; `origin` names it in errors (a path or a profile).
/// A relative `camera.calibration` is taken from the working directory.
pub fn parse(text: &str, origin: &str) -> Result<CellConfig, ConfigError> {
    parse_in(text, origin, Path::new("."))
}

fn parse_in(text: &str, origin: &str, dir: &Path) -> Result<CellConfig, ConfigError> {
    let mut config: CellConfig = toml::from_str(text).map_err(|e| parse_error(text, origin, &e))?;
    if let Some(file) = &config.camera.calibration {
        config.camera.intrinsics = camera_file(&dir.join(file), config.camera.width, config.camera.height, origin)?;
    }
    for m in config.bus.models.values_mut() {
        if let Some(esi) = &mut m.esi {
            *esi = dir.join(&*esi);
        }
    }
    validate::check(&config).map_err(|f| ConfigError::invalid(origin, f))?;
    Ok(config)
}

/// A TOML error as a [`ConfigError`]: a value outside a closed set becomes the same precise
/// refusal as a value out of range (file, key, value, the allowed ones); anything else keeps
/// toml's message, which points at the line.
fn parse_error(text: &str, origin: &str, e: &toml::de::Error) -> ConfigError {
    let message = e.message();
    let parse = || ConfigError::Parse { file: origin.to_string(), message: e.to_string() };
    let (Some(span), Some(rest)) = (e.span(), message.strip_prefix("unknown variant `")) else { return parse() };
    let Some((value, expected)) = rest.split_once("`, expected ") else { return parse() };
    let key = key_at(text, span.start).unwrap_or_else(|| "?".into());
    let expected = expected.replace('`', "");
    ConfigError::Invalid { file: origin.to_string(), key, value: format!("{value:?}"), expected }
}

/// The dotted key whose value starts at byte `at` of `text`: its table's header, the inline
/// tables it sits in on its line, and its own name.
fn key_at(text: &str, at: usize) -> Option<String> {
    let before = text.get(..at)?;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let table = before[..line_start]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('['))
        .map(|l| l.trim_matches(|c| c == '[' || c == ']').trim().to_string());
    let mut path: Vec<String> = table.into_iter().collect();
    // `a = { b = { c = ` on the line: a, b, then c.
    let (mut name, mut in_value) = (String::new(), false);
    for c in before[line_start..].chars() {
        match c {
            '{' => {
                path.push(std::mem::take(&mut name));
                in_value = false;
            }
            '}' => {
                path.pop();
                name.clear();
                in_value = true;
            }
            ',' => {
                name.clear();
                in_value = false;
            }
            '=' => in_value = true,
            c if !in_value && (c.is_alphanumeric() || c == '_' || c == '-') => name.push(c),
            _ => {}
        }
    }
    path.push(name);
    Some(path.into_iter().filter(|p| !p.is_empty()).collect::<Vec<_>>().join("."))
}

/// The intrinsics of a camera file (`width`, `height`, `[intrinsics]`; other keys ignored),
/// which must be for the configured image size.
fn camera_file(path: &Path, width: usize, height: usize, origin: &str) -> Result<Intrinsics, ConfigError> {
    #[derive(serde::Deserialize)]
    struct File {
        width: usize,
        height: usize,
        intrinsics: Intrinsics,
    }
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| ConfigError::Io { file: name.clone(), message: format!("camera.calibration of {origin}: {e}") })?;
    let f: File =
        toml::from_str(&text).map_err(|e| ConfigError::Parse { file: name.clone(), message: e.to_string() })?;
    if (f.width, f.height) != (width, height) {
        return Err(ConfigError::Invalid {
            file: origin.to_string(),
            key: "camera.calibration".into(),
            value: format!("{name:?} (for {}x{})", f.width, f.height),
            expected: format!("a calibration of the configured {width}x{height} image"),
        });
    }
    Ok(f.intrinsics)
}

impl ConfigError {
    /// The error for a refused value of the file or profile `origin`.
    pub fn invalid(origin: &str, (key, value, expected): validate::Failure) -> Self {
        ConfigError::Invalid { file: origin.to_string(), key, value, expected }
    }
}

/// Reads, parses and validates a configuration file.
pub fn load(path: &Path) -> Result<CellConfig, ConfigError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| ConfigError::Io { file: path.display().to_string(), message: e.to_string() })?;
    parse_in(&text, &path.display().to_string(), path.parent().unwrap_or(Path::new(".")))
}

/// A `[services]` table naming every service under `prefix`, to append to a cell file so
/// that its processes meet no other cell's (tests, benchmarks beside a running cell).
pub fn services_under(prefix: &str) -> String {
    format!(
        "\n[services]\nframes = \"{prefix}/frames\"\nfeatures = \"{prefix}/features\"\nrobot_state = \"{prefix}/state\"\ncommands = \"{prefix}/commands\"\n"
    )
}

/// The file at `path` when given, else the demo profile (what every `--config` option means).
pub fn load_or_demo(path: Option<&Path>) -> Result<CellConfig, ConfigError> {
    match path {
        Some(p) => load(p),
        None => Ok(demo()),
    }
}

/// The demo profile, parsed.
pub fn demo() -> CellConfig {
    parse(DEMO, "profiles/demo.toml").expect("the shipped demo profile is valid")
}
