//! Geometric Jacobian of the Panda at the TCP, in the base frame.

use nalgebra::SMatrix;

use crate::fk::{Chain, chain};
use crate::panda::DOF;

/// A 6x7 matrix (nalgebra has no alias of that size): the arm Jacobian.
pub type Matrix6x7<T> = SMatrix<T, 6, DOF>;

/// Geometric Jacobian at the TCP, expressed in the base frame.
///
/// Rows 0..3 map joint rates to the TCP's linear velocity (m/s per rad/s),
/// rows 3..6 to its angular velocity (rad/s per rad/s). Column `i` is
/// `[z_i x (p_tcp - p_i); z_i]` with `z_i` and `p_i` the axis and origin of
/// joint `i`'s frame.
pub fn jacobian(q: &[f64; DOF]) -> Matrix6x7<f64> {
    jacobian_from_chain(&chain(q))
}

/// The Jacobian of an already evaluated chain.
#[inline]
pub(crate) fn jacobian_from_chain(ch: &Chain) -> Matrix6x7<f64> {
    let mut j = Matrix6x7::zeros();
    for i in 0..DOF {
        let z = ch.rot[i].column(2).into_owned();
        let v = z.cross(&(ch.tcp_pos - ch.pos[i]));
        let mut col = j.column_mut(i);
        col[0] = v.x;
        col[1] = v.y;
        col[2] = v.z;
        col[3] = z.x;
        col[4] = z.y;
        col[5] = z.z;
    }
    j
}
