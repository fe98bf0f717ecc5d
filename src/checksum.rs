//! SHA-256 checksums as lowercase hex, and absolute path names, for manifests, shard indexes
//! and artifact metadata.

use sha2::{Digest, Sha256};

pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

/// Lowercase hex of a digest (for hashers fed incrementally).
pub fn hex(digest: &[u8]) -> String {
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// A path as artifacts name it: absolute where it exists, so the artifact can be checked from
/// anywhere.
pub fn absolute_display(p: &std::path::Path) -> String {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf()).display().to_string()
}
