//! One instance per namespace: a second one is refused with a plain message naming the running
//! one; what dead processes left behind in iceoryx2 is cleaned on start.

use iceoryx2::node::Node;
use iceoryx2::prelude::*;

/// The pid of another live process whose iceoryx2 node is named `name`, if there is one.
pub fn running_pid(name: &str) -> Option<u32> {
    shm_schema::node_pid(name)
}

/// Removes the stale resources of dead nodes; `(cleaned, failed)`.
pub fn cleanup_dead_nodes(node: &Node<ipc::Service>) -> (usize, usize) {
    let s = node.try_cleanup_dead_nodes();
    (s.cleanups as usize, s.failed_cleanups as usize)
}
