//! What the tester reads under a candidate, kept from one run to the next.
//!
//! A candidate's prediction at a web's test points is a function of the candidate (its
//! id; its settings are part of the pipeline's), the web's data (catalog entry, μ0, case
//! and every test point with its logged conditions) and the parameter vector, and, to the
//! solver's tolerance, of the warm starts earlier solves of the same engine left. [`Memo`]
//! keeps each prediction under a key hashed from the engine's [`Namespace`] (its role,
//! its web's data written out in full by the `Debug` form, in which an `f64` is printed
//! to the digits that read back to the same bits, and the parameters' bits of every
//! reading the engine solved before this one), failed predictions included.
//!
//! A run that starts from the previous run's memo replays the work of every web whose
//! data did not change without a solve: its fits ask for the same parameter vectors in
//! the same order and read the numbers the previous run solved. Where an engine's
//! readings part from the previous run's (a fit whose shared parameter now sees one more
//! web, a candidate the design can now detect), its keys are new from there on: the
//! engine first solves the readings it was given, to stand where it would have stood,
//! and goes on solving. The results are those of a run without the memo, bit for bit
//! (`models::WebEngine`). A value that depends on its inputs alone, with no history
//! (a web's baseline start from the grid sweeps), is kept under [`key_of`] its inputs
//! written out in full. The memo belongs
//! to the program and settings that filled it: the pipeline stores it with the shared
//! fingerprint and reads it only under the same one.
//!
//! File format ([`Memo::to_bytes`]): the magic `webtraction-memo/1\n`, the fingerprint's
//! length (u32) and bytes, the entry count (u64), then per entry in key order the 16-byte
//! key, a length (u32; `u32::MAX` for a failed prediction) and that many f64, and last
//! the SHA-256 of everything before it; little endian throughout. A file whose checksum
//! does not match is not read. Only the entries this run used are written, so the file tracks the
//! dataset and does not grow with its history.

use std::collections::{BTreeMap, HashMap};
use std::sync::Mutex;

use sha2::{Digest, Sha256};
use thiserror::Error;

use super::data::WebData;

/// The key of one prediction.
pub type Key = [u8; 16];

/// One engine's position in its history of readings: its role and its web, then every
/// reading it has solved (or would have solved) so far, chained.
///
/// A role names one engine of a run (`models::WebEngine`): the candidate's id, and for an
/// engine made for one job the job's inputs too. The key of a reading hashes the chain of
/// every reading before it, so the memo answers a reading only when the engine asked for
/// exactly the same readings in the same order before it: the history its warm starts
/// came from is the one the stored value was solved after. A history that parts from the
/// previous run's (a fit coupled through a shared parameter once a web changed, a
/// candidate that became detectable) finds no key from there on and is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Namespace([u8; 32]);

impl Namespace {
    /// The start of the history of `role` on `web`.
    pub fn new(role: &str, web: &WebData) -> Self {
        let mut h = Sha256::new();
        h.update(b"webtraction-memo/1\0");
        h.update(role.as_bytes());
        h.update(b"\0");
        h.update(format!("{web:?}").as_bytes());
        Self(h.finalize().into())
    }

    /// The key of the next reading, at the parameter vector `params` (as bits); the
    /// history moves on past it.
    pub fn next(&mut self, params: &[u64]) -> Key {
        let mut h = Sha256::new();
        h.update(self.0);
        for p in params {
            h.update(p.to_le_bytes());
        }
        self.0 = h.finalize().into();
        let mut k = [0u8; 16];
        k.copy_from_slice(&self.0[..16]);
        k
    }
}

/// The key of a value that depends on `inputs` alone, not on a history of readings
/// (written out in full, as [`Namespace::new`] writes a web), under `role`.
pub fn key_of(role: &str, inputs: &str) -> Key {
    let mut h = Sha256::new();
    h.update(b"webtraction-memo/1 value\0");
    h.update(role.as_bytes());
    h.update(b"\0");
    h.update(inputs.as_bytes());
    let mut k = [0u8; 16];
    k.copy_from_slice(&h.finalize()[..16]);
    k
}

#[derive(Debug, Default)]
struct State {
    /// Every entry read or computed.
    entries: HashMap<Key, Option<Vec<f64>>>,
    /// The entries this run asked for (what is written back).
    used: BTreeMap<Key, ()>,
    hits: usize,
    misses: usize,
}

/// Predictions by key (module doc); shared by every web and candidate of a run.
#[derive(Debug, Default)]
pub struct Memo {
    state: Mutex<State>,
}

/// Why a memo file was not read.
#[derive(Debug, Error, PartialEq)]
pub enum MemoError {
    #[error("not a memo file (magic)")]
    Magic,
    #[error("written under other settings or another program")]
    Fingerprint,
    #[error("truncated at byte {0}")]
    Truncated(usize),
    #[error("{0} bytes after the last entry")]
    Trailing(usize),
    #[error("checksum does not match")]
    Checksum,
}

impl Memo {
    pub fn new() -> Self {
        Self::default()
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        // A worker that panicked leaves the map consistent (each insert is one call).
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The prediction under `key`, if known (counted as a hit or a miss).
    pub fn get(&self, key: &Key) -> Option<Option<Vec<f64>>> {
        let mut s = self.lock();
        let found = s.entries.get(key).cloned();
        match found {
            Some(_) => {
                s.hits += 1;
                s.used.insert(*key, ());
            }
            None => s.misses += 1,
        }
        found
    }

    /// Keep `value` under `key` (the first value stored under a key stays).
    pub fn put(&self, key: Key, value: Option<Vec<f64>>) {
        let mut s = self.lock();
        s.entries.entry(key).or_insert(value);
        s.used.insert(key, ());
    }

    /// Lookups answered, and not answered, since the memo was made.
    pub fn counts(&self) -> (usize, usize) {
        let s = self.lock();
        (s.hits, s.misses)
    }

    /// Entries this run used.
    #[cfg(test)]
    fn used(&self) -> usize {
        self.lock().used.len()
    }

    /// The entries this run used, under `fingerprint` (module doc).
    pub fn to_bytes(&self, fingerprint: &str) -> Vec<u8> {
        let s = self.lock();
        let mut out = Vec::new();
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&(fingerprint.len() as u32).to_le_bytes());
        out.extend_from_slice(fingerprint.as_bytes());
        out.extend_from_slice(&(s.used.len() as u64).to_le_bytes());
        for k in s.used.keys() {
            out.extend_from_slice(k);
            match &s.entries[k] {
                None => out.extend_from_slice(&u32::MAX.to_le_bytes()),
                Some(v) => {
                    out.extend_from_slice(&(v.len() as u32).to_le_bytes());
                    for x in v {
                        out.extend_from_slice(&x.to_le_bytes());
                    }
                }
            }
        }
        let sum: [u8; 32] = Sha256::digest(&out).into();
        out.extend_from_slice(&sum);
        out
    }

    /// A memo read from `bytes`, written under `fingerprint`; none of its entries counts
    /// as used until a lookup asks for it.
    pub fn from_bytes(bytes: &[u8], fingerprint: &str) -> Result<Self, MemoError> {
        let body = bytes.len().checked_sub(32).ok_or(MemoError::Truncated(0))?;
        let (bytes, sum) = bytes.split_at(body);
        let mut r = Reader { bytes, at: 0 };
        if r.take(MAGIC.len())? != MAGIC {
            return Err(MemoError::Magic);
        }
        let n = r.u32()? as usize;
        if r.take(n)? != fingerprint.as_bytes() {
            return Err(MemoError::Fingerprint);
        }
        let count = r.u64()?;
        let mut entries = HashMap::new();
        for _ in 0..count {
            let mut k = [0u8; 16];
            k.copy_from_slice(r.take(16)?);
            let len = r.u32()?;
            let v = if len == u32::MAX {
                None
            } else {
                let raw = r.take(8 * len as usize)?;
                Some(
                    raw.chunks_exact(8)
                        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                        .collect(),
                )
            };
            entries.insert(k, v);
        }
        if r.at != bytes.len() {
            return Err(MemoError::Trailing(bytes.len() - r.at));
        }
        if Sha256::digest(bytes).as_slice() != sum {
            return Err(MemoError::Checksum);
        }
        Ok(Self {
            state: Mutex::new(State {
                entries,
                ..State::default()
            }),
        })
    }
}

const MAGIC: &[u8] = b"webtraction-memo/1\n";

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], MemoError> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.bytes.len())
            .ok_or(MemoError::Truncated(self.at))?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u32(&mut self) -> Result<u32, MemoError> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().expect("4")))
    }
    fn u64(&mut self) -> Result<u64, MemoError> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().expect("8")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn filled() -> (Memo, Key, Key, Key) {
        let m = Memo::new();
        let (a, b, c) = ([1u8; 16], [2u8; 16], [3u8; 16]);
        m.put(a, Some(vec![0.1, -2.5e-300, f64::MIN_POSITIVE]));
        m.put(b, None);
        m.put(c, Some(Vec::new()));
        (m, a, b, c)
    }

    #[test]
    fn a_file_reads_back_every_used_entry_bit_for_bit() {
        let (m, a, b, c) = filled();
        let bytes = m.to_bytes("fp");
        let back = Memo::from_bytes(&bytes, "fp").unwrap();
        let got = back.get(&a).unwrap().unwrap();
        let want = [0.1f64, -2.5e-300, f64::MIN_POSITIVE];
        assert!(got
            .iter()
            .zip(want)
            .all(|(x, y)| x.to_bits() == y.to_bits()));
        assert_eq!(got.len(), 3);
        assert_eq!(back.get(&b), Some(None));
        assert_eq!(back.get(&c), Some(Some(Vec::new())));
        assert_eq!(back.get(&[9u8; 16]), None);
        assert_eq!(back.counts(), (3, 1));
    }

    #[test]
    fn only_what_a_run_used_is_written() {
        let (m, a, _, _) = filled();
        let back = Memo::from_bytes(&m.to_bytes("fp"), "fp").unwrap();
        assert_eq!(back.used(), 0);
        back.get(&a);
        let again = Memo::from_bytes(&back.to_bytes("fp"), "fp").unwrap();
        assert!(again.get(&a).is_some());
        assert_eq!(again.get(&[2u8; 16]), None, "an entry not used is dropped");
    }

    #[test]
    fn a_file_of_other_settings_or_damaged_is_refused() {
        let (m, _, _, _) = filled();
        let bytes = m.to_bytes("fp");
        assert_eq!(
            Memo::from_bytes(&bytes, "other").unwrap_err(),
            MemoError::Fingerprint
        );
        assert_eq!(
            Memo::from_bytes(b"parquet", "fp").unwrap_err(),
            MemoError::Truncated(0)
        );
        let mut bad = bytes.clone();
        bad[0] ^= 1;
        assert_eq!(Memo::from_bytes(&bad, "fp").unwrap_err(), MemoError::Magic);
        // A flipped bit in a value reads as a file, and the checksum refuses it.
        // The last value of entry a, before the entries b and c (key and length each).
        let value_at = bytes.len() - 32 - 2 * (16 + 4) - 8;
        let mut flipped = bytes.clone();
        flipped[value_at] ^= 0x10;
        assert_eq!(
            Memo::from_bytes(&flipped, "fp").unwrap_err(),
            MemoError::Checksum
        );
        let mut sum = bytes.clone();
        *sum.last_mut().unwrap() ^= 1;
        assert_eq!(
            Memo::from_bytes(&sum, "fp").unwrap_err(),
            MemoError::Checksum
        );
        // Cut short: an entry, a value or the checksum missing.
        for cut in [bytes.len() - 1, bytes.len() - 33, bytes.len() - 41, 30] {
            assert!(
                Memo::from_bytes(&bytes[..cut], "fp").is_err(),
                "cut at {cut}"
            );
        }
    }

    #[test]
    fn a_key_names_the_whole_history_before_it() {
        // The same reading after a different history has another key, so the memo
        // cannot answer it with a value solved after other warm starts.
        let start = Namespace([7; 32]);
        let (a, b, c) = ([1u64], [2u64], [3u64]);
        let keys = |seq: &[&[u64]]| -> Vec<Key> {
            let mut ns = start;
            seq.iter().map(|p| ns.next(p)).collect()
        };
        let abc = keys(&[&a, &b, &c]);
        assert_eq!(abc, keys(&[&a, &b, &c]), "the same history, the same keys");
        assert_eq!(keys(&[&a, &c])[0], abc[0]);
        assert_ne!(keys(&[&a, &c])[1], abc[2], "c after a is not c after a, b");
        assert_ne!(keys(&[&b, &a])[1], abc[0]);
        let mut other = Namespace([8; 32]);
        assert_ne!(other.next(&a), abc[0], "another engine, another key");
    }

    #[test]
    fn the_first_value_under_a_key_stays() {
        let m = Memo::new();
        m.put([5; 16], Some(vec![1.0]));
        m.put([5; 16], Some(vec![2.0]));
        assert_eq!(m.get(&[5; 16]), Some(Some(vec![1.0])));
    }
}
