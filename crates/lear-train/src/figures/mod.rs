//! Figures of training and evaluation (plotters PNGs).
