//! WebDataset tar shards `{split}-{000000..}.tar`: per sample `<key>.json`, one `.npy` per
//! feature group, and `<key>.<i>.jpg` per frame or `<key>.thumbs.npy`.

use super::features::GROUPS;
use super::sample::{Images, Sample};
use super::{tar, ShardEntry};
use sha2::{Digest, Sha256};
use std::io::Write;
use std::path::PathBuf;

pub fn files(s: &Sample, window: usize) -> Result<Vec<(String, Vec<u8>)>, serde_json::Error> {
    let key = &s.key;
    let mut files = vec![(format!("{key}.json"), serde_json::to_vec(&s.meta)?)];
    for (g, vals) in GROUPS.iter().zip(&s.groups) {
        files.push((format!("{key}.{}.npy", g.name), tar::npy_f32(&[window, g.columns.len()], vals)));
    }
    if let Some(z) = &s.z_p {
        files.push((format!("{key}.z_p.npy"), tar::npy_f32(&[z.len()], z)));
    }
    if let Some(a) = &s.aug_action {
        files.push((format!("{key}.aug_action.npy"), tar::npy_f32(&[window, 3], a)));
    }
    match &s.images {
        Images::Jpeg(v) => files.extend(v.iter().enumerate().map(|(i, b)| (format!("{key}.{i}.jpg"), b.clone()))),
        Images::Thumbs { width, height, data } => files.push((format!("{key}.thumbs.npy"), tar::npy("|u1", &[window, *height, *width, 3], data))),
    }
    Ok(files)
}

struct Open {
    file: String,
    out: std::io::BufWriter<std::fs::File>,
    hasher: Sha256,
    bytes: u64,
    samples: u64,
}

/// The shards of one split.
pub struct TarSink {
    dir: PathBuf,
    split: String,
    limit: u64,
    window: usize,
    current: Option<Open>,
    count: usize,
    pub done: Vec<ShardEntry>,
}

impl TarSink {
    pub fn new(dir: PathBuf, split: &str, limit: u64, window: usize) -> Self {
        TarSink { dir, split: split.into(), limit, window, current: None, count: 0, done: Vec::new() }
    }

    pub fn add(&mut self, s: &Sample) -> std::io::Result<()> {
        let files = files(s, self.window).map_err(std::io::Error::other)?;
        let size: u64 = files.iter().map(|(_, b)| tar::entry_size(b.len())).sum();
        if self.current.as_ref().is_some_and(|c| c.samples > 0 && c.bytes + size + 1024 > self.limit) {
            self.close_current()?;
        }
        if self.current.is_none() {
            let file = format!("{}-{:06}.tar", self.split, self.count);
            self.count += 1;
            let f = std::fs::File::create(self.dir.join(&file))?;
            self.current = Some(Open { file, out: std::io::BufWriter::new(f), hasher: Sha256::new(), bytes: 0, samples: 0 });
        }
        let c = self.current.as_mut().expect("open shard");
        for (name, data) in &files {
            let mut buf = Vec::with_capacity(tar::entry_size(data.len()) as usize);
            c.bytes += tar::append(&mut buf, name, data)?;
            c.hasher.update(&buf);
            c.out.write_all(&buf)?;
        }
        c.samples += 1;
        Ok(())
    }

    fn close_current(&mut self) -> std::io::Result<()> {
        let Some(mut c) = self.current.take() else { return Ok(()) };
        let mut end = Vec::new();
        c.bytes += tar::finish(&mut end)?;
        c.hasher.update(&end);
        c.out.write_all(&end)?;
        c.out.flush()?;
        let sha256 = crate::checksum::hex(&c.hasher.finalize());
        self.done.push(ShardEntry { file: c.file, split: self.split.clone(), samples: c.samples, bytes: c.bytes, sha256 });
        Ok(())
    }

    pub fn finish(mut self) -> std::io::Result<Vec<ShardEntry>> {
        self.close_current()?;
        Ok(self.done)
    }
}
