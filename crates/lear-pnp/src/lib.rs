//! P3P + LO-MSAC RANSAC + Levenberg-Marquardt and LEAR's flow-to-pose
#![warn(missing_docs)]
