//! The fleet's one protocol rule: which tasks a weight version opens, and which episodes
//! are too old to learn from. The learner publishes it, the workers obey it, and the plan
//! sizes the shared-memory queue by it.

/// The tasks that weights of one version let workers play: `first_needed .. end`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TaskWindow {
    /// The first task of the update in progress: earlier ones are learned from already.
    pub first_needed: u64,
    /// One past the last task these weights may play.
    pub end: u64,
}

impl TaskWindow {
    /// The window opened by the weights after `updates` updates: the tasks of update
    /// `updates` and of the `max_policy_lag` updates after it (capped at `total` tasks), so
    /// no episode is played from weights more than `max_policy_lag` updates old.
    pub fn opened_by(updates: u64, tasks_per_update: u64, max_policy_lag: u64, total: u64) -> Self {
        TaskWindow {
            first_needed: updates * tasks_per_update,
            end: ((updates + 1 + max_policy_lag) * tasks_per_update).min(total),
        }
    }

    /// The tasks that can be out at once: one update's and `max_policy_lag` more.
    pub fn width(tasks_per_update: u64, max_policy_lag: u64) -> u64 {
        (max_policy_lag + 1) * tasks_per_update
    }

    /// The next task of worker `slot` of `slots` (which plays the tasks k with
    /// k % slots == slot) at or after `next`, skipping those learned from already; `None`
    /// while it lies beyond the window (the worker waits for newer weights).
    pub fn next_for_slot(&self, next: u64, slot: u64, slots: u64) -> Option<u64> {
        let next = if next < self.first_needed {
            self.first_needed + (slot + slots - self.first_needed % slots) % slots
        } else {
            next
        };
        (next < self.end).then_some(next)
    }

    /// Whether an episode played from weights of `version` is too old for the update in
    /// progress, `current`.
    pub fn is_stale(version: u64, current: u64, max_policy_lag: u64) -> bool {
        version + max_policy_lag < current
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_open_their_update_and_the_lag_after_it() {
        let w = TaskWindow::opened_by(2, 4, 1, 100);
        assert_eq!(
            w,
            TaskWindow {
                first_needed: 8,
                end: 16
            }
        );
        assert_eq!(TaskWindow::opened_by(24, 4, 1, 100).end, 100);
        assert_eq!(TaskWindow::width(4, 1), 8);
        // Slot 1 of 3 plays 1, 4, 7, ...: past 8 its next is 10.
        assert_eq!(w.next_for_slot(4, 1, 3), Some(10));
        assert_eq!(w.next_for_slot(13, 1, 3), Some(13));
        assert_eq!(w.next_for_slot(16, 1, 3), None);
        assert!(TaskWindow::is_stale(0, 2, 1) && !TaskWindow::is_stale(1, 2, 1));
    }
}
