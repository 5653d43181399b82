//! `webtraction fit`: the measurement stage, then the contact-parameter study, and the
//! study's tables (declared in `crate::tables`).

use crate::fit::study::{Study, StudyConfig};
use crate::measure::Measurements;
use crate::output::parquet::{OutputError, Table};
use crate::output::provenance::Provenance;

/// The study's tables. The provenance should carry `config_json(cfg)`; it is added when
/// the caller left it empty.
pub fn tables(
    _m: &Measurements,
    s: &Study,
    cfg: &StudyConfig,
    prov: &Provenance,
) -> Result<Vec<Table>, OutputError> {
    let mut p = prov.clone();
    if p.config_json.is_empty() {
        p.config_json = config_json(cfg);
    }
    crate::tables::study_tables(s, &p)
}

pub use crate::tables::config_json;
