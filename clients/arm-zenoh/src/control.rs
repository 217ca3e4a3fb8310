//! Who holds the arm through the bridge. The daemon sees the bridge as the holder (its
//! commands carry the bridge's pid, so the daemon's own dead-holder check is about the
//! bridge's process); the bridge knows which remote client asked, by the Zenoh id the
//! client's queries carry, and gives control back when that client's liveliness token goes.

use armd_ipc_types::{CommandCode, Reply, ReplyStatus};

/// The remote client that took control, and the daemon's token for it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Holder {
    pub client: String,
    pub token: u64,
}

/// Control taken through the bridge, as far as the bridge has seen.
#[derive(Debug, Default)]
pub struct Control {
    holder: Option<Holder>,
}

impl Control {
    /// Follows one forwarded command and its reply.
    pub fn observe(&mut self, client: &str, code: u32, reply: &Reply) {
        if reply.status != ReplyStatus::Ok.code() {
            return;
        }
        match CommandCode::from_code(code) {
            Some(CommandCode::TakeControl) => {
                self.holder = Some(Holder {
                    client: client.to_string(),
                    token: reply.token,
                })
            }
            Some(CommandCode::ReleaseControl) => self.holder = None,
            _ => {}
        }
    }

    /// The holder, taken out, if `client` is it (its token has gone).
    pub fn vanished(&mut self, client: &str) -> Option<Holder> {
        if self.holder.as_ref().is_some_and(|h| h.client == client) {
            self.holder.take()
        } else {
            None
        }
    }

    /// The holder, taken out (the bridge is stopping).
    pub fn take(&mut self) -> Option<Holder> {
        self.holder.take()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reply(status: ReplyStatus, token: u64) -> Reply {
        Reply {
            status: status.code(),
            token,
            ..Default::default()
        }
    }

    #[test]
    fn only_the_client_that_took_control_is_released_and_only_once() {
        let mut c = Control::default();
        let take = CommandCode::TakeControl.code();
        c.observe("a", take, &reply(ReplyStatus::ControlHeld, 0));
        assert_eq!(
            c.vanished("a"),
            None,
            "a refused take-control holds nothing"
        );
        c.observe("a", take, &reply(ReplyStatus::Ok, 42));
        assert_eq!(c.vanished("b"), None);
        let h = c.vanished("a").unwrap();
        assert_eq!((h.client.as_str(), h.token), ("a", 42));
        assert_eq!(c.vanished("a"), None);
        c.observe("a", take, &reply(ReplyStatus::Ok, 43));
        c.observe(
            "a",
            CommandCode::ReleaseControl.code(),
            &reply(ReplyStatus::Ok, 0),
        );
        assert_eq!(c.take(), None, "released by the client itself");
    }
}
