//! Models the unit tests share.

use hexa_model::{DmdcDynamics, Dynamics, Kinematics, VehicleModel};
use nalgebra::Matrix4;

/// Each velocity follows its command with a 1/1.5 s time constant, no coupling.
pub(crate) fn first_order() -> VehicleModel {
    VehicleModel {
        name: "first-order".into(),
        kinematics: Kinematics::default(),
        dynamics: Dynamics::Dmdc(DmdcDynamics {
            a: Matrix4::from_diagonal_element(-1.5),
            b: Matrix4::from_diagonal_element(1.5),
        }),
    }
}
