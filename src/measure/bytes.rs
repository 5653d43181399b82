//! Every reader on bytes in memory, each followed by the reduction the pipeline applies
//! to what it returns. This is the surface the fuzz targets (`fuzz/`, outside the normal
//! build) and their corpus regression test drive: any input must give a value or an
//! [`IngestError`], never a panic, a hang or an allocation beyond the budget.

use std::path::Path;

use super::reduce::{compression_curve, reduce_friction, reduce_traction};
use crate::ingest::budget::{map_working_set, MemoryBudget};
use crate::ingest::error::IngestError;
use crate::ingest::heightmap::{over_budget, parse_ascii, read_x3p_from, HeightMap};
use crate::ingest::logs::{
    log_text, parse_compression, parse_friction, parse_rollers, parse_traction, parse_webs,
};
use crate::stats::contact::{fit_beta, fit_curvature};
use crate::stats::roughness::{roughness_owned, FeatureOptions};

/// Which reader to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reader {
    X3p,
    Ascii,
    Traction,
    Friction,
    Compression,
    Webs,
    Rollers,
}

impl Reader {
    pub const ALL: [Reader; 7] = [
        Reader::X3p,
        Reader::Ascii,
        Reader::Traction,
        Reader::Friction,
        Reader::Compression,
        Reader::Webs,
        Reader::Rollers,
    ];

    /// Name of the fuzz target and of its corpus folder.
    pub fn name(self) -> &'static str {
        match self {
            Reader::X3p => "x3p",
            Reader::Ascii => "ascii",
            Reader::Traction => "traction",
            Reader::Friction => "friction",
            Reader::Compression => "compression",
            Reader::Webs => "webs",
            Reader::Rollers => "rollers",
        }
    }

    pub fn from_name(name: &str) -> Option<Reader> {
        Reader::ALL.into_iter().find(|r| r.name() == name)
    }
}

/// What an accepted input reduced to (counts only: enough to show the data were used).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Accepted {
    /// Points of a map, rows of a log, entries of a catalog.
    pub items: usize,
}

fn reduce_map(m: HeightMap) -> Accepted {
    let n = m.z.len();
    let _ = roughness_owned(m.nx, m.ny, m.dx, m.dy, m.z, &FeatureOptions::default());
    Accepted { items: n }
}

/// Run `reader` on `bytes` (named `label` in errors) within `budget`.
pub fn read_bytes(
    reader: Reader,
    label: &Path,
    bytes: &[u8],
    budget: &MemoryBudget,
) -> Result<Accepted, IngestError> {
    match reader {
        Reader::X3p => {
            let (m, _held) = read_x3p_from(label, std::io::Cursor::new(bytes), budget)?;
            Ok(reduce_map(m))
        }
        Reader::Ascii => {
            let mut held = budget.reserve(bytes.len() as u64).map_err(|o| {
                over_budget(label, format!("ASCII map of {} bytes", bytes.len()), o)
            })?;
            let text = crate::ingest::text::decode_utf8(label, bytes.to_vec())?;
            let m = parse_ascii(label, &text, |nx, ny| {
                held.grow(map_working_set(nx as u64, ny as u64, 0))
                    .map_err(|o| over_budget(label, format!("height map {nx} x {ny}"), o))
            })?;
            Ok(reduce_map(m))
        }
        Reader::Traction => {
            let log = parse_traction(label, &log_text(label, bytes)?)?;
            let p = reduce_traction(&log, 0.0508);
            Ok(Accepted {
                items: log.time_s.len().max(p.limits.len()),
            })
        }
        Reader::Friction => {
            let log = parse_friction(label, &log_text(label, bytes)?)?;
            let _ = reduce_friction(&log);
            Ok(Accepted {
                items: log.time_s.len(),
            })
        }
        Reader::Compression => {
            let log = parse_compression(label, &log_text(label, bytes)?)?;
            let (p, d) = compression_curve(&log);
            let _ = fit_beta(&p, &d, 3e-6);
            let _ = fit_curvature(&p, &d);
            Ok(Accepted { items: p.len() })
        }
        Reader::Webs => {
            let c = parse_webs(label, &log_text(label, bytes)?)?;
            Ok(Accepted {
                items: c.entries.len(),
            })
        }
        Reader::Rollers => {
            let c = parse_rollers(label, &log_text(label, bytes)?)?;
            Ok(Accepted {
                items: c.entries.len(),
            })
        }
    }
}
