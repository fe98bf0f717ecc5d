//! Reading and writing the JSON and TOML files of the stages' artifacts, with errors that
//! name the path (and, for a file that parses but has the wrong shape, the field).

use crate::error::{io_at, json_at, CommonError};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::path::Path;

/// Reads a JSON file; a parse error names the path and the field.
pub fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T, CommonError> {
    let bytes = std::fs::read(path).map_err(io_at(path))?;
    let mut de = serde_json::Deserializer::from_slice(&bytes);
    serde_path_to_error::deserialize(&mut de).map_err(|e| json_at(path, field_reason(&e.path().to_string(), &e.inner().to_string())))
}

/// What [`folder_kind`] calls a folder with a `routes/` folder.
pub const RAW_ROOT_KIND: &str = "a raw PDD root";

/// The folder a pipeline run keeps its stage fingerprints in: what marks a run directory.
pub const RUN_DIR_MARKER: &str = ".fingerprints";

/// What a folder holds, told by the files pdd writes there, for an error naming a folder of
/// another kind than expected; None when it holds none of them.
pub fn folder_kind(dir: &Path) -> Option<String> {
    if dir.join("manifest.json").is_file() {
        return Some("a converted pdd dataset (the output of `pdd convert`)".into());
    }
    if let Ok(meta) = read_json::<serde_json::Value>(&dir.join("artifact.json")) {
        if let Some(kind) = meta["kind"].as_str() {
            return Some(format!("an artifact of kind `{kind}`"));
        }
    }
    for (file, what) in [
        ("eval.json", "the output folder of `pdd policy eval`"),
        ("align_score.json", "the output folder of `pdd align-score`"),
        ("index.json", "the output folder of `pdd export`"),
        ("stats.json", "the output folder of `pdd stats`"),
        ("assignment.json", "a study folder (the output of `pdd study clips`)"),
    ] {
        if dir.join(file).is_file() {
            return Some(what.into());
        }
    }
    if dir.join(RUN_DIR_MARKER).is_dir() {
        return Some("a pipeline run directory (the `run_dir` of `pdd pipeline run`)".into());
    }
    dir.join("routes").is_dir().then(|| RAW_ROOT_KIND.into())
}

/// Reads `dir/file`, where `dir` must be `expected` (e.g. "the output folder of `pdd
/// cluster`"): without the file, the error says what the folder is instead (or that it does
/// not exist).
pub fn read_json_in<T: DeserializeOwned>(dir: &Path, file: &str, expected: &str) -> Result<T, CommonError> {
    read_json(&expect_file(dir, file, expected)?)
}

/// `dir/file`, where `dir` must be `expected`; without the file, the error says what the
/// folder is instead (or that it does not exist).
pub fn expect_file(dir: &Path, file: &str, expected: &str) -> Result<std::path::PathBuf, CommonError> {
    let path = dir.join(file);
    if !path.is_file() {
        return Err(CommonError::WrongKind { path: dir.to_path_buf(), what: what_it_is(dir, file), expected: expected.into() });
    }
    Ok(path)
}

/// `dir/sub`, a folder, where `dir` must be `expected` (see [`expect_file`]).
pub fn expect_dir(dir: &Path, sub: &str, expected: &str) -> Result<std::path::PathBuf, CommonError> {
    let path = dir.join(sub);
    if !path.is_dir() {
        return Err(CommonError::WrongKind { path: dir.to_path_buf(), what: what_it_is(dir, &format!("{sub}/")), expected: expected.into() });
    }
    Ok(path)
}

/// What `dir` is, for an error about a folder that lacks `lacking`: "does not exist", "is a
/// file", "is <its kind>" ([`folder_kind`]) or "holds no <lacking>".
pub fn what_it_is(dir: &Path, lacking: &str) -> String {
    if !dir.exists() {
        "does not exist".into()
    } else if !dir.is_dir() {
        "is a file".into()
    } else {
        folder_kind(dir).map_or_else(|| format!("holds no {lacking}"), |k| format!("is {k}"))
    }
}

/// Reads a configuration file: TOML when it ends in `.toml`, else JSON. Absent fields keep
/// their defaults where the type says so.
pub fn read_config<T: DeserializeOwned>(path: &Path) -> Result<T, CommonError> {
    if path.extension().is_some_and(|e| e == "toml") {
        let text = std::fs::read_to_string(path).map_err(io_at(path))?;
        parse_toml(&text).map_err(|reason| json_at(path, reason))
    } else {
        read_json(path)
    }
}

/// Parses TOML `text`; an error is one line naming the key where it is one (`field
/// `synth.drivers`: invalid type ...`) or the line and column of a syntax error, without the
/// source excerpt `toml` draws under its message.
pub fn parse_toml<T: DeserializeOwned>(text: &str) -> Result<T, String> {
    let at = |e: &toml::de::Error| match e.span() {
        Some(span) => {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
            format!("line {line}, column {column}: {}", e.message().trim())
        }
        None => e.message().trim().to_string(),
    };
    let de = toml::de::Deserializer::parse(text).map_err(|e| at(&e))?;
    serde_path_to_error::deserialize(de).map_err(|e| {
        let field = e.path().to_string();
        let reason = e.inner().message().trim().to_string();
        if field == "." {
            crate::error::suggest_field(&reason)
        } else {
            field_reason(&field, &reason)
        }
    })
}

fn field_reason(field: &str, reason: &str) -> String {
    format!("field `{field}`: {}", crate::error::suggest_field(reason))
}

/// Writes `value` as pretty-printed JSON (no trailing newline).
pub fn write_json<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<(), CommonError> {
    let bytes = serde_json::to_vec_pretty(value).map_err(|e| json_at(path, e.to_string()))?;
    std::fs::write(path, bytes).map_err(io_at(path))
}

/// Writes `bytes` to `path` through `<path>.tmp` and a rename, so that a reader never sees a
/// half-written file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CommonError> {
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(".tmp");
    let tmp = path.with_file_name(name);
    std::fs::write(&tmp, bytes).map_err(io_at(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io_at(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize, PartialEq)]
    struct Cfg {
        #[allow(dead_code)]
        outer: Inner,
    }

    #[derive(Debug, serde::Deserialize, PartialEq)]
    struct Inner {
        #[allow(dead_code)]
        n: usize,
    }

    #[test]
    fn errors_name_the_path_and_the_field() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.json");
        std::fs::write(&p, r#"{"outer": {"n": "x"}}"#).unwrap();
        let e = read_json::<Cfg>(&p).unwrap_err().to_string();
        assert!(e.starts_with(&p.display().to_string()) && e.contains("field `outer.n`"), "{e}");
        let missing = read_json::<Cfg>(&dir.path().join("nope.json")).unwrap_err().to_string();
        assert_eq!(missing.matches("No such file").count(), 1, "the cause once: {missing}");
        let t = dir.path().join("c.toml");
        std::fs::write(&t, "[outer]\nn = 3\n").unwrap();
        assert_eq!(read_config::<Cfg>(&t).unwrap(), Cfg { outer: Inner { n: 3 } });
        let out = dir.path().join("w.json");
        write_atomic(&out, b"{}").unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), b"{}");
        assert!(!dir.path().join("w.json.tmp").exists());
    }
}
