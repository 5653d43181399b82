//! `webtraction fit`: the measurement stage, then the contact-parameter study, and the
//! study's tables (declared in `crate::tables`).
//!
//! What the fits may use ([`fit_view`]), so that nothing good is silently dropped and
//! every fit and diagnosis table agrees on the set of webs:
//! - a web is fitted on one nonvented roller ([`fit_roller`]: of those its logs name, the
//!   one with the most logs; ties: the first in natural order). Its logs on another
//!   nonvented roller are a warning each in `rejects`; they and its logs on grooved
//!   rollers stay in the view, are never fitted, and are predicted from the fit
//!   (`traction_predictions`, `traction_loss_speeds` and `roller_transfer` per roller). A
//!   web whose logs are all on grooved rollers cannot be fitted: an error on its folder
//!   `traction/<web>/` (field `roller_id`);
//! - a web with traction points but no μ0 (no low-speed friction strip read, no
//!   `[fit.mu0_override]` for it) cannot be fitted: an error in `rejects` on its folder
//!   `friction/<web>/` (field `mu0`) says so and how to fix it. Its measurements stay in
//!   the measurement tables; no fit or diagnosis table has it;
//! - a web the study still could not fit ([`drop_unfitted`]: the model refused its
//!   inputs) is an error the same way, and its rows leave every study table.

use std::collections::{BTreeMap, BTreeSet};

use super::dataset::web_folder;
use crate::fit::study::{fit_roller, FitConfig, Study, StudyConfig};
use crate::ingest::error::quote;
use crate::measure::{bounded, Measurements, Reject, Severity};
use crate::output::parquet::{OutputError, Table};
use crate::output::provenance::Provenance;
use crate::output::schema::natural_cmp;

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

/// The measurements the fits and the diagnosis see (see the module doc), and the rows
/// of `rejects` that say what was left out and why.
pub fn fit_view(m: &Measurements, fit: &FitConfig) -> (Measurements, Vec<Reject>) {
    let mut rejects = Vec::new();
    let mut view = m.clone();
    // One nonvented roller per web for the fit; the web's logs on its other rollers stay
    // in the view, predicted from that fit (never fitted).
    let mut per_web: BTreeMap<&str, BTreeMap<&str, usize>> = BTreeMap::new();
    for t in m.traction.iter().filter(|t| t.roller.grooves.is_none()) {
        *per_web
            .entry(&t.web_id)
            .or_default()
            .entry(&t.roller_id)
            .or_default() += 1;
    }
    let webs: BTreeSet<&str> = m.traction.iter().map(|t| t.web_id.as_str()).collect();
    let mut unfittable = BTreeSet::new();
    for web in webs {
        let Some(keep) = fit_roller(m, web) else {
            let logs = m.traction.iter().filter(|t| t.web_id == web).count();
            rejects.push(Reject::error(
                web_folder("traction", web),
                Some("roller_id"),
                format!(
                    "web {} cannot be fitted: its {logs} traction logs are all on grooved rollers, and alpha, beta are fitted on a nonvented roller (then predicted on the grooved ones); they are in traction_points but in no fit or diagnosis table. Add traction logs on a nonvented roller",
                    quote(web)
                ),
            ));
            unfittable.insert(web.to_string());
            continue;
        };
        let smooth = &per_web[web];
        if smooth.len() < 2 {
            continue;
        }
        let mut order: Vec<(&str, usize)> = smooth.iter().map(|(r, n)| (*r, *n)).collect();
        order.sort_by(|a, b| b.1.cmp(&a.1).then_with(|| natural_cmp(a.0, b.0)));
        let counts = order
            .iter()
            .map(|(r, n)| format!("{r}: {n}"))
            .collect::<Vec<_>>()
            .join(", ");
        for t in m
            .traction
            .iter()
            .filter(|t| t.web_id == web && t.roller_id != keep && t.roller.grooves.is_none())
        {
            rejects.push(Reject {
                file: t.file.clone(),
                line: None,
                entry: None,
                field: Some("roller_id".into()),
                reason: bounded(format!(
                    "web {} has traction logs on {} nonvented rollers ({counts}); alpha, beta are fitted on one, {}: this log on {} is not fitted but compared with the prediction from that fit (roller_transfer)",
                    quote(web),
                    order.len(),
                    quote(keep),
                    quote(&t.roller_id)
                )),
                severity: Severity::Warning,
            });
        }
    }
    view.traction.retain(|t| !unfittable.contains(&t.web_id));
    // μ0 for every web with points.
    let webs: BTreeSet<String> = view.traction.iter().map(|t| t.web_id.clone()).collect();
    let mut no_mu0 = BTreeSet::new();
    for web in &webs {
        let mu0 = match fit.mu0_override.get(web) {
            Some(v) => Some(*v),
            None => m.mu_low_speed(web).map(|s| s.mean),
        };
        if mu0.is_some_and(f64::is_finite) {
            continue;
        }
        let folder = web_folder("friction", web);
        let rejected = m
            .rejects
            .iter()
            .filter(|r| {
                r.severity == Severity::Error && r.file.starts_with(&folder) && r.file != folder
            })
            .count();
        let strips = if rejected > 0 {
            format!(
                "its {rejected} friction strip file(s) under {folder} were rejected (see above)"
            )
        } else {
            format!("{folder} holds no friction strip")
        };
        let points = view.traction.iter().filter(|t| &t.web_id == web).count();
        rejects.push(Reject::error(
            folder,
            Some("mu0"),
            format!(
                "web {} cannot be fitted: it has no mu0 ({strips}, and [fit.mu0_override] does not set it); its {points} traction points are in traction_points but in no fit or diagnosis table. Add low-speed friction strips, or set `{web} = <mu0>` in [fit.mu0_override] of the pipeline file",
                quote(web)
            ),
        ));
        no_mu0.insert(web.clone());
    }
    view.traction.retain(|t| !no_mu0.contains(&t.web_id));
    (view, rejects)
}

/// Webs of `view` with traction points that the study gave no fit (the model refused
/// their inputs): an error row each, and their rows removed from every study table.
pub fn drop_unfitted(view: &Measurements, study: &mut Study) -> Vec<Reject> {
    let fitted: BTreeSet<String> = study.fits.iter().map(|f| f.web_id.clone()).collect();
    let mut webs: Vec<&str> = view
        .traction
        .iter()
        .map(|t| t.web_id.as_str())
        .filter(|w| !fitted.contains(*w))
        .collect();
    webs.sort_by(|a, b| natural_cmp(a, b));
    webs.dedup();
    let keep = |w: &str| fitted.contains(w);
    study.sensitivity.retain(|f| keep(&f.web_id));
    study.surface.retain(|s| keep(&s.web_id));
    study.predictions.retain(|p| keep(&p.web_id));
    study.loss_speeds.retain(|l| keep(&l.web_id));
    study.transfer.retain(|t| keep(&t.web_id));
    webs.into_iter()
        .map(|w| {
            Reject::error(
                web_folder("traction", w),
                None,
                format!(
                "web {} cannot be fitted: the model refuses its catalog entry, roller or test conditions (no fit was attempted); its traction points are in traction_points but in no fit or diagnosis table",
                quote(w)
                ),
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::study;

    #[test]
    fn a_web_the_study_could_not_fit_leaves_every_study_table_with_its_reason() {
        // Webs 5 and 8 of the paper's data, a quick study; then web 8 as the model would
        // leave it when it refuses the web's inputs: no fit, but rows elsewhere.
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/paper-1999");
        let mut m = crate::pipeline::ingest::measure(&root, &Default::default()).unwrap();
        let two = |w: &str| w == "web5" || w == "web8";
        m.webs.retain(|w| two(&w.web_id));
        m.traction.retain(|t| two(&t.web_id));
        m.friction.retain(|f| two(&f.web_id));
        let mut cfg = StudyConfig::default();
        cfg.fit.grid_points = 3;
        cfg.fit.refine = false;
        cfg.predict.points = 3;
        let (view, left_out) = fit_view(&m, &cfg.fit);
        assert!(left_out.is_empty(), "{left_out:?}");
        let mut s = study::run(&view, &cfg);
        let webs = |s: &Study| -> BTreeSet<String> {
            let mut all = BTreeSet::new();
            all.extend(s.sensitivity.iter().map(|r| r.web_id.clone()));
            all.extend(s.surface.iter().map(|r| r.web_id.clone()));
            all.extend(s.predictions.iter().map(|r| r.web_id.clone()));
            all.extend(s.loss_speeds.iter().map(|r| r.web_id.clone()));
            all
        };
        assert!(webs(&s).contains("web8"), "the quick study covers web 8");
        assert!(drop_unfitted(&view, &mut s).is_empty(), "both webs fitted");
        s.fits.retain(|f| f.web_id != "web8");
        let rejects = drop_unfitted(&view, &mut s);
        assert_eq!(rejects.len(), 1, "{rejects:?}");
        let r = &rejects[0];
        assert_eq!(r.file, "traction/web8/");
        assert_eq!(r.severity, Severity::Error);
        assert!(
            r.reason.contains("\"web8\" cannot be fitted"),
            "{}",
            r.reason
        );
        let left: Vec<String> = webs(&s).into_iter().collect();
        assert_eq!(left, ["web5"], "no study table keeps a row of web 8");
    }
}
