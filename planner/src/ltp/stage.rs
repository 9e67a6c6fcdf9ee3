//! The FHOCP's stage variables: stage j of the horizon has
//! z_j = [x̃_j; u_j] = [s, d, ψ, ν, α₋, ω₋, α, ω], the state ξ_j of Eq.
//! (11) augmented with the previous input, so that the jerk bound and the
//! comfort term's rates, which couple consecutive inputs, are stage-local.
//! Here are their names, sizes and scales.

use nalgebra::{SMatrix, SVector};

/// Augmented state size (s, d, ψ, ν, α₋, ω₋).
pub(crate) const NX: usize = 6;
/// Input size (α, ω).
pub(crate) const NU: usize = 2;
/// Stage variables [x̃; u].
pub(crate) const NZ: usize = NX + NU;

/// Local indices of a stage's variables; the first four are also those
/// of ξ = [s, d, ψ, ν].
pub(crate) const S: usize = 0;
pub(crate) const D: usize = 1;
pub(crate) const PSI: usize = 2;
pub(crate) const V: usize = 3;
/// The previous stage's α and ω, carried in the state.
pub(crate) const ACC_PREV: usize = 4;
pub(crate) const YAW_PREV: usize = 5;
pub(crate) const ACC: usize = 6;
pub(crate) const YAW: usize = 7;

/// Variable scales: s [m], d [m], ψ [rad], ν [m/s], then α [m/s²] and ω
/// [rad/s] (twice: carried and current). Clarabel solves in these scaled
/// variables (DESIGN.md §6: roughly halves its interior-point iterations);
/// the proximal term and the step norm are measured in them.
pub(crate) const SCALE: [f64; NZ] = [100.0, 1.0, 0.1, 10.0, 1.0, 0.05, 1.0, 0.05];

pub(crate) type VecZ = SVector<f64, NZ>;
pub(crate) type MatZ = SMatrix<f64, NZ, NZ>;
pub(crate) type VecX = SVector<f64, NX>;
pub(crate) type MatX = SMatrix<f64, NX, NX>;
