//! What building a multibody robot needs beyond rapier's API, shared by
//! the arm and the hand: finding a body's link, making one joint follow
//! another.

use rapier3d::prelude::*;

use crate::config::SimError;

/// `(link id, assembly id)` of `body`'s link in `mb`: the first indexes
/// couplings, the second the multibody's coordinates.
pub(crate) fn link_ids(mb: &Multibody, body: RigidBodyHandle) -> Result<(usize, usize), SimError> {
    mb.links()
        .find(|l| l.rigid_body_handle() == body)
        .map(|l| (l.link_id(), l.assembly_id()))
        .ok_or_else(|| SimError::Scene("link not in multibody".to_string()))
}

/// Makes the joint of `follower` move exactly as the joint of `leader`
/// (their first coordinates; one actuator driving both, as a gripper's
/// fingers or a finger's tendon-coupled J1 and J2).
pub(crate) fn follow(
    mb: &mut Multibody,
    leader: RigidBodyHandle,
    follower: RigidBodyHandle,
) -> Result<(), SimError> {
    let (link1, _) = link_ids(mb, leader)?;
    let (link2, _) = link_ids(mb, follower)?;
    mb.add_dof_coupling(MultibodyDofCoupling {
        link1,
        dof1: 0,
        axis1: 0,
        link2,
        dof2: 0,
        axis2: 0,
        coeff: 1.0,
        offset: 0.0,
    });
    Ok(())
}
