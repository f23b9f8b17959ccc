//! Poincaré maps (filled in by the stability analysis).
