//! Training and evaluation of EVLoc, LEAR and the ablations (lear-reference.md §3, §9, §10).
#![warn(missing_docs)]

pub mod figures;
