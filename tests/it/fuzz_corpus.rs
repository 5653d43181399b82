//! The fuzz corpus and crash reproducers as regression tests (issue 11): every file of
//! `fuzz/corpus/<reader>/` and `fuzz/regressions/<reader>/` goes through its reader and
//! reduction (`ingest::bytes::read_bytes`, what the fuzz targets run) and must give a
//! value or a typed error naming the input — never a panic. Each reader's corpus must
//! also hold inputs it accepts, so that the accepting paths stay covered.

use std::path::{Path, PathBuf};

use webtraction::ingest::MemoryBudget;
use webtraction::measure::bytes::{read_bytes, Reader};

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = match std::fs::read_dir(dir) {
        Ok(rd) => rd
            .map(|e| e.unwrap().path())
            .filter(|p| p.is_file())
            .collect(),
        Err(_) => Vec::new(),
    };
    v.sort();
    v
}

#[test]
fn every_corpus_file_and_reproducer_gives_a_typed_result() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    // The fuzz targets' budget.
    let budget = MemoryBudget::new(256 << 20);
    let mut total = 0;
    for reader in Reader::ALL {
        let (mut ok, mut rejected) = (0, 0);
        for sub in ["corpus", "regressions"] {
            for p in files(&root.join(sub).join(reader.name())) {
                let bytes = std::fs::read(&p).unwrap();
                let label = Path::new("input");
                match read_bytes(reader, label, &bytes, &budget) {
                    Ok(_) => ok += 1,
                    Err(e) => {
                        let msg = e.to_string();
                        assert!(msg.starts_with("input"), "{}: {msg}", p.display());
                        assert!(msg.chars().count() < 1000, "{}: {msg}", p.display());
                        rejected += 1;
                    }
                }
                assert_eq!(budget.in_use(), 0, "{}: budget not given back", p.display());
            }
        }
        eprintln!("{:12} {ok:4} accepted {rejected:4} rejected", reader.name());
        assert!(ok > 0, "{}: no accepted input in the corpus", reader.name());
        total += ok + rejected;
    }
    assert!(total >= 20, "corpus of {total} files");
}
