//! What a surrogate is told agrees with what the simulation judges: the
//! operator reads no success quantity of the simulation, so its
//! instructions must name the same target.

#[test]
fn the_drawer_operator_is_told_the_simulations_target_opening() {
    assert_eq!(
        teleop_operator::plans::drawer::TOLD_OPENING,
        teleop_sim::tasks::drawer::TARGET_OPENING
    );
}

#[test]
fn every_field_a_person_cannot_see_is_a_field_of_its_task() {
    // So the view's refusal to read it guards a real field.
    for &(task, name) in teleop_operator::PRIVILEGED {
        assert!(
            task.spec().observation_field(name).is_some(),
            "{}: {name}",
            task.spec().name
        );
    }
}
