//! Kinematics of the 7-DoF arm: the Panda model, forward kinematics, the
//! geometric Jacobian and damped-least-squares inverse kinematics.

pub mod panda;
