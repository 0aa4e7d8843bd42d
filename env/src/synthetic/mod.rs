//! Synthetic episodes on procedural houses: paths, instructions and datasets in the real
//! R2R, REVERIE and RxR formats.
