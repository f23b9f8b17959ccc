//! The CSV column convention (docs/conventions.md, "CSV columns"), checked on a header: every
//! column names its unit after the quantity, or is one of the columns without a unit.

/// The unit suffixes the tool writes: `_<unit>`, a product as `N_m`, a quotient with `per`, a
/// power as a trailing digit.
pub const UNIT_SUFFIXES: [&str; 9] = [
    "_s",
    "_m",
    "_rad",
    "_rad_per_s",
    "_N_m",
    "_J",
    "_Hz",
    "_per_s3",
    "_per_s4",
];

/// Columns without a unit: counts, indices, booleans (0/1), names, dimensionless numbers (the
/// return map's eigenvalues, the benchmark's relative model error), and `det` of trajectory.csv
/// (the observability determinant of whichever map the observer uses, s⁻³ or s⁻⁴:
/// dimensionless by convention), and RABBIT's phase variable `s` (0 to 1 along a step).
pub const UNITLESS: [&str; 27] = [
    "step",
    "steps",
    "steps_completed",
    "requested",
    "phase",
    "steps_to_cycle",
    "median_steps",
    "walks",
    "on_cycle",
    "seeds",
    "index",
    "series",
    "seed",
    "observer",
    "feedback",
    "estimator",
    "grade",
    "guard",
    "converged",
    "implicit",
    "walked",
    "outcome",
    "re",
    "im",
    "modulus",
    "model_error",
    "det",
];

/// Checks the header line of `text` (the CSV file `name`): every field carries a known unit
/// suffix after a quantity name, or is in [`UNITLESS`]; no field appears twice.
pub fn check_header(name: &str, text: &str) {
    let header = text.lines().next().unwrap_or("");
    let fields: Vec<&str> = header.split(',').collect();
    for (i, f) in fields.iter().enumerate() {
        assert!(
            !fields[..i].contains(f),
            "{name}: column `{f}` appears twice in `{header}`"
        );
        if UNITLESS.contains(f) {
            continue;
        }
        assert!(
            UNIT_SUFFIXES
                .iter()
                .any(|u| f.len() > u.len() && f.ends_with(u)),
            "{name}: column `{f}` names no unit (known suffixes {UNIT_SUFFIXES:?}, unitless columns {UNITLESS:?}); header `{header}`"
        );
    }
}
