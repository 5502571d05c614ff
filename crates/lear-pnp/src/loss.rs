//! Robust losses of the Levenberg–Marquardt refinement, in PoseLib's convention: a loss is a
//! function of the **squared** residual, `ρ(r²)`, and its IRLS weight is `ρ′(r²)`
//! (pnp.md §2.6, §2.8; lear-reference.md §8.3).

/// A robust loss with its scale. Scales are in the units of the residual (the refinement converts
/// pixels to its own units, see [`crate::ransac::PnpOptions`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RobustLoss {
    /// Plain least squares: `ρ = r²`, weight 1.
    Trivial,
    /// Huber with threshold `δ`: `ρ = r²` for `r ≤ δ`, `2δr − δ²` beyond; weight 1 or `δ/r`.
    /// (`ρ` is twice the textbook Huber; the minimiser is the same.) LEAR's final refinement.
    Huber(f64),
    /// Cauchy with scale `δ`: `ρ = δ² ln(1 + r²/δ²)`, weight `1/(1 + r²/δ²)`. PoseLib's default.
    Cauchy(f64),
    /// Truncated quadratic with threshold `τ`: `ρ = min(r², τ²)`, weight 1 inside, 0 outside.
    /// The RANSAC local optimisation (pnp.md §2.6).
    Truncated(f64),
}

impl RobustLoss {
    /// `ρ(r²)` for a squared residual `r2`.
    #[inline]
    pub fn loss(&self, r2: f64) -> f64 {
        match *self {
            RobustLoss::Trivial => r2,
            RobustLoss::Huber(d) => {
                if r2 <= d * d {
                    r2
                } else {
                    2.0 * d * r2.sqrt() - d * d
                }
            }
            RobustLoss::Cauchy(d) => d * d * (r2 / (d * d)).ln_1p(),
            RobustLoss::Truncated(t) => r2.min(t * t),
        }
    }

    /// IRLS weight `ρ′(r²)` for a squared residual `r2`.
    #[inline]
    pub fn weight(&self, r2: f64) -> f64 {
        match *self {
            RobustLoss::Trivial => 1.0,
            RobustLoss::Huber(d) => {
                if r2 <= d * d {
                    1.0
                } else {
                    d / r2.sqrt()
                }
            }
            RobustLoss::Cauchy(d) => 1.0 / (1.0 + r2 / (d * d)),
            RobustLoss::Truncated(t) => {
                if r2 < t * t {
                    1.0
                } else {
                    0.0
                }
            }
        }
    }

    /// The same loss with its scale multiplied by `factor` (pixels → refinement units).
    pub fn scaled(&self, factor: f64) -> RobustLoss {
        match *self {
            RobustLoss::Trivial => RobustLoss::Trivial,
            RobustLoss::Huber(d) => RobustLoss::Huber(d * factor),
            RobustLoss::Cauchy(d) => RobustLoss::Cauchy(d * factor),
            RobustLoss::Truncated(t) => RobustLoss::Truncated(t * factor),
        }
    }

    /// The scale parameter (0 for [`RobustLoss::Trivial`]).
    pub fn scale(&self) -> f64 {
        match *self {
            RobustLoss::Trivial => 0.0,
            RobustLoss::Huber(d) | RobustLoss::Cauchy(d) | RobustLoss::Truncated(d) => d,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The weight must be the derivative of the loss with respect to r² (IRLS).
    fn check_weight_is_derivative(loss: RobustLoss) {
        for &r in &[0.01, 0.3, 0.9, 1.7, 4.0, 25.0] {
            let r2: f64 = r * r;
            let h = 1e-6 * r2;
            let numeric = (loss.loss(r2 + h) - loss.loss(r2 - h)) / (2.0 * h);
            let w = loss.weight(r2);
            assert!((numeric - w).abs() < 1e-6, "{loss:?} at r = {r}: dρ/dr² {numeric} vs weight {w}");
        }
    }

    #[test]
    fn weights_are_derivatives() {
        check_weight_is_derivative(RobustLoss::Trivial);
        check_weight_is_derivative(RobustLoss::Huber(1.0));
        check_weight_is_derivative(RobustLoss::Cauchy(1.0));
        // Truncated: derivative 1 inside, 0 outside (away from the kink at τ).
        check_weight_is_derivative(RobustLoss::Truncated(1.2));
    }

    #[test]
    fn huber_values() {
        let l = RobustLoss::Huber(2.0);
        assert_eq!(l.loss(1.0), 1.0);
        assert_eq!(l.weight(1.0), 1.0);
        assert_eq!(l.loss(4.0), 4.0); // r = δ: continuous
        assert_eq!(l.loss(9.0), 2.0 * 2.0 * 3.0 - 4.0);
        assert_eq!(l.weight(16.0), 0.5);
    }

    #[test]
    fn cauchy_values() {
        let l = RobustLoss::Cauchy(1.0);
        assert!((l.loss(1.0) - 2f64.ln()).abs() < 1e-15);
        assert_eq!(l.weight(1.0), 0.5);
        assert_eq!(l.weight(0.0), 1.0);
    }

    #[test]
    fn truncated_values() {
        let l = RobustLoss::Truncated(2.0);
        assert_eq!(l.loss(3.0), 3.0);
        assert_eq!(l.loss(5.0), 4.0);
        assert_eq!(l.weight(3.99), 1.0);
        assert_eq!(l.weight(4.0), 0.0); // strict `<`, as the MSAC inlier test
    }

    #[test]
    fn trivial_values() {
        assert_eq!(RobustLoss::Trivial.loss(7.5), 7.5);
        assert_eq!(RobustLoss::Trivial.weight(1e9), 1.0);
    }

    #[test]
    fn scaling() {
        assert_eq!(RobustLoss::Huber(6.0).scaled(0.5), RobustLoss::Huber(3.0));
        assert_eq!(RobustLoss::Trivial.scaled(3.0).scale(), 0.0);
    }
}
