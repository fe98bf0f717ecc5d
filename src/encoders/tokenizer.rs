//! The profile tokenizer (tokenizers crate): a WordPiece tokenizer built from the profile
//! texts (BERT normalisation and pre-tokenisation, lower-cased), or a given `tokenizer.json`.
//! Encoding wraps the tokens in [CLS] .. [SEP] when the vocabulary has them, truncates, and
//! pads a batch to its longest sequence.

use super::error::EncodersError;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use tokenizers::normalizers::bert::BertNormalizer;
use tokenizers::pre_tokenizers::bert::BertPreTokenizer;
use tokenizers::{NormalizedString, Normalizer, OffsetReferential, OffsetType, PreTokenizedString, PreTokenizer, Tokenizer};

pub const SPECIAL: [&str; 5] = ["[PAD]", "[UNK]", "[CLS]", "[SEP]", "[MASK]"];

fn tk(e: impl std::fmt::Display) -> EncodersError {
    EncodersError::Tokenizer(e.to_string())
}

/// Builds a WordPiece tokenizer from `texts`: BERT normalisation (lower-cased) and
/// pre-tokenisation, then a vocabulary of the special tokens, every character seen (word
/// initial and `##` continuation, so nothing seen is unknown), and the most frequent whole
/// words up to `vocab_size` (ties in alphabetical order). Deterministic: the same texts give
/// the same `tokenizer.json` bytes (the tokenizers crate's trainer breaks ties in hash order).
pub fn train(texts: &[String], vocab_size: usize) -> Result<Tokenizer, EncodersError> {
    let normalizer = BertNormalizer::new(true, true, None, true);
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    for text in texts {
        let mut n = NormalizedString::from(text.as_str());
        normalizer.normalize(&mut n).map_err(tk)?;
        let mut p = PreTokenizedString::from(n);
        BertPreTokenizer.pre_tokenize(&mut p).map_err(tk)?;
        for (word, _, _) in p.get_splits(OffsetReferential::Original, OffsetType::Byte) {
            *counts.entry(word.to_string()).or_default() += 1;
        }
    }
    let mut vocab: Vec<String> = SPECIAL.iter().map(|s| s.to_string()).collect();
    let chars: BTreeSet<char> = counts.keys().flat_map(|w| w.chars()).collect();
    vocab.extend(chars.iter().map(|c| c.to_string()));
    vocab.extend(chars.iter().map(|c| format!("##{c}")));
    let mut words: Vec<(&String, &usize)> = counts.iter().filter(|(w, _)| w.chars().count() > 1).collect();
    words.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
    let room = vocab_size.saturating_sub(vocab.len());
    vocab.extend(words.into_iter().take(room).map(|(w, _)| w.clone()));
    let vocab_json: serde_json::Map<String, serde_json::Value> =
        vocab.iter().enumerate().map(|(i, t)| (t.clone(), serde_json::Value::from(i))).collect();
    let added: Vec<serde_json::Value> = SPECIAL
        .iter()
        .enumerate()
        .map(|(i, t)| serde_json::json!({"id": i, "content": t, "single_word": false, "lstrip": false, "rstrip": false, "normalized": false, "special": true}))
        .collect();
    let json = serde_json::json!({
        "version": "1.0",
        "truncation": null,
        "padding": null,
        "added_tokens": added,
        "normalizer": {"type": "BertNormalizer", "clean_text": true, "handle_chinese_chars": true, "strip_accents": null, "lowercase": true},
        "pre_tokenizer": {"type": "BertPreTokenizer"},
        "post_processor": null,
        "decoder": null,
        "model": {"type": "WordPiece", "unk_token": "[UNK]", "continuing_subword_prefix": "##", "max_input_chars_per_word": 100, "vocab": vocab_json},
    });
    let tokenizer: Tokenizer = json.to_string().parse().map_err(tk)?;
    Ok(tokenizer)
}

/// Loads a `tokenizer.json`. Its own padding and truncation settings (all-MiniLM-L6-v2's pads
/// every sequence to 128) are switched off: [`encode`] truncates to `max_tokens` and pads a
/// batch itself, so that padding is known and masked.
pub fn load(path: &Path) -> Result<Tokenizer, EncodersError> {
    let mut tok = Tokenizer::from_file(path).map_err(|e| EncodersError::Tokenizer(format!("{}: {e}", path.display())))?;
    tok.with_padding(None);
    tok.with_truncation(None).map_err(tk)?;
    Ok(tok)
}

pub fn save(tokenizer: &Tokenizer, path: &Path) -> Result<(), EncodersError> {
    tokenizer.save(path, true).map_err(|e| EncodersError::Tokenizer(format!("{}: {e}", path.display())))
}

/// A padded batch of token ids.
#[derive(Debug, Clone, PartialEq)]
pub struct Batch {
    /// (batch, t) row-major.
    pub ids: Vec<u32>,
    pub lengths: Vec<usize>,
    pub t: usize,
}

/// Encodes texts, at most `max_tokens` tokens each (the closing [SEP] kept), padded to the
/// longest with [PAD] (or id 0 when the vocabulary has no [PAD]).
pub fn encode(tokenizer: &Tokenizer, texts: &[String], max_tokens: usize) -> Result<Batch, EncodersError> {
    let cls = tokenizer.token_to_id("[CLS]");
    let sep = tokenizer.token_to_id("[SEP]");
    let pad = tokenizer.token_to_id("[PAD]").unwrap_or(0);
    let mut seqs = Vec::new();
    for text in texts {
        let enc = tokenizer.encode(text.as_str(), false).map_err(tk)?;
        let mut ids: Vec<u32> = Vec::new();
        ids.extend(cls);
        ids.extend(enc.get_ids());
        let room = max_tokens - usize::from(sep.is_some());
        ids.truncate(room);
        ids.extend(sep);
        if ids.is_empty() {
            ids.push(tokenizer.token_to_id("[UNK]").unwrap_or(0));
        }
        seqs.push(ids);
    }
    let t = seqs.iter().map(Vec::len).max().unwrap_or(1);
    let mut ids = Vec::with_capacity(seqs.len() * t);
    let mut lengths = Vec::new();
    for s in &seqs {
        lengths.push(s.len());
        ids.extend(s);
        ids.extend(std::iter::repeat_n(pad, t - s.len()));
    }
    Ok(Batch { ids, lengths, t })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trained_tokenizer_round_trips_and_pads() {
        let texts = vec!["Keeps a very long following distance.".to_string(), "Drives well above the limit; overtakes often.".to_string()];
        let tok = train(&texts, 200).unwrap();
        // Whole words are tokens; an unseen word falls back to characters, not [UNK].
        let enc = tok.encode("Keeps driver zebra", false).unwrap();
        let tokens = enc.get_tokens();
        assert_eq!(tokens[0], "keeps");
        assert_eq!(tokens[1..7].join(" "), "d ##r ##i ##v ##e ##r");
        assert_eq!(tokens[7], "[UNK]", "z was never seen: {tokens:?}");
        let small = train(&texts, 40).unwrap();
        assert!(small.get_vocab_size(true) <= 5 + 2 * 26 && small.get_vocab_size(true) < tok.get_vocab_size(true));
        let b = encode(&tok, &texts, 64).unwrap();
        assert_eq!(b.lengths.len(), 2);
        assert_eq!(b.ids.len(), 2 * b.t);
        assert_eq!(b.t, *b.lengths.iter().max().unwrap());
        assert_eq!(b.ids[0], tok.token_to_id("[CLS]").unwrap());
        let short = b.lengths.iter().position(|&n| n < b.t).unwrap();
        assert_eq!(b.ids[short * b.t + b.t - 1], tok.token_to_id("[PAD]").unwrap());
        let trunc = encode(&tok, &texts, 4).unwrap();
        assert_eq!(trunc.lengths, vec![4, 4]);
        assert_eq!(trunc.ids[3], tok.token_to_id("[SEP]").unwrap());
        // A tokenizer.json with its own fixed padding and truncation loads without them.
        let mut fixed = tok.clone();
        fixed.with_padding(Some(tokenizers::PaddingParams { strategy: tokenizers::PaddingStrategy::Fixed(128), ..Default::default() }));
        fixed.with_truncation(Some(tokenizers::TruncationParams { max_length: 3, ..Default::default() })).unwrap();
        let dir = tempfile::tempdir().unwrap();
        save(&fixed, &dir.path().join("t.json")).unwrap();
        assert_eq!(encode(&load(&dir.path().join("t.json")).unwrap(), &texts, 64).unwrap(), b);
        let again = train(&texts, 200).unwrap();
        assert_eq!(again.to_string(false).unwrap(), tok.to_string(false).unwrap());
    }
}
