//! `biped reproduce`: every figure of the paper (and two extensions) with the data behind it,
//! `claims.json`, `summary.json`, `report.html` and `REPORT.md`, from one command. It computes
//! the results once, then hands them to the figures and to the report, which only read them.

use crate::cli::ReproduceArgs;
use crate::computed::{self, Computed};
use crate::figures::rabbit::RABBIT_FIGURES;
use crate::figures::{self, FIGURES};
use crate::output::write_json;
use crate::report;
use anyhow::{Context, Result};
use rayon::prelude::*;
use std::time::Instant;

pub fn run(a: &ReproduceArgs) -> Result<()> {
    let start = Instant::now();
    let dir = &a.out;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let settings = computed::Settings::new(a.quick);
    // Figures, the animation and the frame strip count as units too.
    let units = settings.work_units() + (FIGURES.len() + RABBIT_FIGURES.len()) as u64 + 2;
    let bar = crate::output::progress_bar(
        units,
        "{spinner} {msg:<22} [{bar:40}] {pos}/{len} {elapsed}",
    );
    if !bar.is_hidden() {
        bar.set_style(bar.style().progress_chars("=> "));
        bar.enable_steady_tick(std::time::Duration::from_millis(200));
    }
    bar.set_message("simulating");
    // RABBIT's section (issue 16) beside the paper's: independent, so in parallel.
    let (d, r) = rayon::join(
        || computed::compute(settings, &bar),
        || computed::rabbit::compute(a.quick),
    );
    let (d, r) = (d?, r.context("RABBIT's section")?);
    bar.set_message("drawing figures");
    let done: Vec<Result<()>> = FIGURES
        .par_iter()
        .map(|f| {
            let r = (f.render)(&d, dir).with_context(|| format!("figure {}", f.doc.id));
            bar.inc(1);
            r
        })
        .chain(RABBIT_FIGURES.par_iter().map(|f| {
            let r = (f.render)(&r, dir).with_context(|| format!("figure {}", f.doc.id));
            bar.inc(1);
            r
        }))
        .chain(
            [
                figures::animation as fn(&Computed, &std::path::Path) -> Result<()>,
                figures::frame_strip,
            ]
            .into_par_iter()
            .map(|f| {
                let r = f(&d, dir).context("animation");
                bar.inc(1);
                r
            }),
        )
        .collect();
    for r in done {
        r?;
    }
    bar.set_message("writing the report");
    let claims = report::claims::claims(&d);
    write_json(&dir.join("claims.json"), &claims)?;
    write_json(&dir.join("summary.json"), &report::summary(&d, &claims))?;
    let docs: Vec<_> = FIGURES.iter().map(|f| &f.doc).collect();
    let rabbit_docs: Vec<_> = RABBIT_FIGURES.iter().map(|f| &f.doc).collect();
    report::write(&d, dir, &claims, &docs, (&r, &rabbit_docs))?;
    bar.finish_and_clear();
    let held = claims.iter().filter(|c| c.holds).count();
    crate::outln!(
        "reproduce ({}): {} figures, {held} of {} claims hold, in {:.1} s",
        if a.quick { "quick" } else { "full" },
        FIGURES.len(),
        claims.len(),
        start.elapsed().as_secs_f64()
    )?;
    for c in claims.iter().filter(|c| !c.holds) {
        crate::outln!("  does not hold: {} — {}", c.claim, c.ours)?;
    }
    crate::outln!("open {}", dir.join("report.html").display())?;
    Ok(())
}
