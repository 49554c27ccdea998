//! Variation-based linearisation about a desired trajectory (the paper's Section 'Variation
//! based linearization', Appendix C): error coordinates, the analytic A(t), B(t), C(t), a
//! numerical Jacobian in the same coordinates, and the reduction to the tangent spaces.
//!
//! Depends on `flatness`, `model`, `math`; must not touch I/O, clocks or threads.

pub mod analytic;
pub mod damped;
pub mod error;
mod layout;
pub mod numeric;
mod operating;
pub mod reduced;

pub use analytic::{Linearization, linearize};
pub use error::{error_from, error_state, psi_R, psi_q, retract, retract_from};
pub use layout::Layout;
pub use numeric::numeric_jacobian;
pub use operating::{operating_point, operating_point_with};
pub use reduced::{Reduced, ZLayout, constraint_rate_check, pbh_margin, reduce, reference_axis, tangent};
