//! A process asked to stop while it opens its ports is not killed
//! outright (which would leave its node and shared memory behind): from
//! its node's creation on, SIGTERM only sets the stop flag its loop reads.
//! Its own test binary: the signal and the flag are process-wide.

use teleop_runtime::ipc::{IpcContext, remove_run_resources, stop_requested};

#[test]
fn sigterm_after_the_node_is_created_asks_to_stop_instead_of_killing() {
    let prefix = format!("tl_stopcap_{:x}_", std::process::id());
    let ctx = IpcContext::new("stop-capture", &prefix).expect("a node");
    // No wait has run yet: iceoryx2 alone would not have captured it.
    // SAFETY: raising a signal in this process; it is captured.
    assert_eq!(unsafe { libc::raise(libc::SIGTERM) }, 0);
    assert!(stop_requested(), "SIGTERM was seen as a stop request");
    assert!(stop_requested(), "and stays seen");
    drop(ctx);
    remove_run_resources(&prefix).expect("the node closed, its resources removed");
}
