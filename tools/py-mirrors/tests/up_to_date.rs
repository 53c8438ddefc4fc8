//! The checked-in mirrors are what shared-types generates now.

#[test]
fn the_checked_in_mirrors_are_current() {
    let generated = teleop_py_mirrors::generate().expect("shared-types can be mirrored");
    let path = teleop_py_mirrors::default_output();
    let checked_in = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        checked_in == generated,
        "{} differs from what shared-types generates: run `{}` to regenerate",
        path.display(),
        teleop_py_mirrors::REGENERATE
    );
}
