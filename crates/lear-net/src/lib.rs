//! EVLoc and LEAR networks in burn, official checkpoint import
#![warn(missing_docs)]
