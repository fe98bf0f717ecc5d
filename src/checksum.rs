//! SHA-256 checksums as lowercase hex, for manifests, shard indexes and artifact metadata.

use sha2::{Digest, Sha256};

pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}
