//! One instance per namespace: a second one is refused with a plain message naming the running
//! one; what dead processes left behind in iceoryx2 is cleaned on start.

use iceoryx2::config::Config;
use iceoryx2::node::{Node, NodeState, NodeView};
use iceoryx2::prelude::*;

/// The pid of another live process whose iceoryx2 node is named `name`, if there is one.
pub fn running_pid(name: &str) -> Option<u32> {
    let me = std::process::id();
    let mut found = None;
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Alive(view) = &state {
            if let Some(d) = view.details() {
                if d.name().as_str() == name && d.process_id().value() as u32 != me {
                    found = Some(d.process_id().value() as u32);
                    return CallbackProgression::Stop;
                }
            }
        }
        CallbackProgression::Continue
    });
    found
}

/// Removes the stale resources of dead nodes; `(cleaned, failed)`.
pub fn cleanup_dead_nodes(node: &Node<ipc::Service>) -> (usize, usize) {
    let s = node.try_cleanup_dead_nodes();
    (s.cleanups as usize, s.failed_cleanups as usize)
}
