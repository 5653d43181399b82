//! Fuzz target: the rollers reader and its reduction on arbitrary bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use webtraction::measure::bytes::{read_bytes, Reader};
use webtraction::ingest::MemoryBudget;

fuzz_target!(|data: &[u8]| {
    // 256 MiB: what one fuzzing process may hold in a map (libFuzzer's -rss_limit_mb is 2048).
    let budget = MemoryBudget::new(256 << 20);
    let _ = read_bytes(Reader::Rollers, std::path::Path::new("input"), data, &budget);
});
