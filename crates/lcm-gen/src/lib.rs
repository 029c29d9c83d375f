//! The LCM type language: parse `.lcm` files ([`parse`]), check them as a
//! whole ([`Schema`]), compute fingerprints exactly as `lcm-gen` does
//! ([`fingerprint`]), and emit Rust code ([`rust`]).
//!
//! Build scripts call [`generate_rust_from_dirs`]; generated code is never
//! committed.

mod ast;
pub mod fingerprint;
mod parse;
pub mod rust;
mod schema;

pub use ast::{Constant, Dim, Member, Primitive, StructDef, TypeRef};
pub use parse::{parse, ParseError};
pub use schema::{Schema, SchemaError};

use std::path::{Path, PathBuf};

/// Everything that can go wrong when generating code from a directory of `.lcm` files.
#[derive(Debug, thiserror::Error)]
pub enum GenError {
    #[error("reading {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Parse(#[from] ParseError),
    #[error(transparent)]
    Schema(#[from] SchemaError),
}

/// All `.lcm` files under `dir`, recursively, in a stable order.
pub fn find_lcm_files(dir: &Path) -> Result<Vec<PathBuf>, GenError> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let entries = std::fs::read_dir(&d).map_err(|source| GenError::Io {
            path: d.clone(),
            source,
        })?;
        for entry in entries {
            let path = entry
                .map_err(|source| GenError::Io {
                    path: d.clone(),
                    source,
                })?
                .path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "lcm") {
                out.push(path);
            }
        }
    }
    out.sort();
    Ok(out)
}

/// Parse every `.lcm` file under the given directories into one checked schema.
pub fn load_schema(dirs: &[&Path]) -> Result<(Schema, Vec<PathBuf>), GenError> {
    let mut files = Vec::new();
    for dir in dirs {
        files.extend(find_lcm_files(dir)?);
    }
    let mut structs = Vec::new();
    for file in &files {
        let src = std::fs::read_to_string(file).map_err(|source| GenError::Io {
            path: file.clone(),
            source,
        })?;
        structs.extend(parse(&src, &file.display().to_string())?);
    }
    Ok((Schema::new(structs)?, files))
}

/// For build scripts: generate Rust for every `.lcm` file under `dirs` and
/// write it to `out`; returns the input files (for `cargo:rerun-if-changed`).
pub fn generate_rust_from_dirs(dirs: &[&Path], out: &Path) -> Result<Vec<PathBuf>, GenError> {
    let (schema, files) = load_schema(dirs)?;
    let code = rust::emit(&schema);
    std::fs::write(out, code).map_err(|source| GenError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    Ok(files)
}
