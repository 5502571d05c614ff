//! Event arrays, windows, STC and Trail filters, time surfaces and event readers
#![warn(missing_docs)]
