//! SE(3), pinhole camera, Euler/quaternion conventions, perturbations and pose errors of LEAR
#![warn(missing_docs)]
