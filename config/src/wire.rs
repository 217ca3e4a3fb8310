//! The configuration's controller kinds and the IPC's controller codes: one exhaustive
//! match each way, so that a new law added to one enum without the other does not compile.

use crate::ControllerKind;
use armd_ipc_types::ControllerCode;

impl From<ControllerKind> for ControllerCode {
    fn from(kind: ControllerKind) -> Self {
        match kind {
            ControllerKind::Off => ControllerCode::Off,
            ControllerKind::Pd => ControllerCode::Pd,
            ControllerKind::Pid => ControllerCode::Pid,
            ControllerKind::PidFf => ControllerCode::PidFf,
            ControllerKind::ModelFf => ControllerCode::ModelFf,
            ControllerKind::Ctc => ControllerCode::Ctc,
        }
    }
}

impl From<ControllerCode> for ControllerKind {
    fn from(code: ControllerCode) -> Self {
        match code {
            ControllerCode::Off => ControllerKind::Off,
            ControllerCode::Pd => ControllerKind::Pd,
            ControllerCode::Pid => ControllerKind::Pid,
            ControllerCode::PidFf => ControllerKind::PidFf,
            ControllerCode::ModelFf => ControllerKind::ModelFf,
            ControllerCode::Ctc => ControllerKind::Ctc,
        }
    }
}

impl ControllerKind {
    /// The kind of a wire code (`State::controller`, `select-controller`'s argument);
    /// `None` for a code this build does not know.
    pub fn from_code(code: u32) -> Option<Self> {
        ControllerCode::from_code(code).map(Self::from)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_maps_to_the_code_of_its_name_and_back() {
        assert_eq!(ControllerKind::ALL.len(), ControllerCode::ALL.len());
        for kind in ControllerKind::ALL {
            let code = ControllerCode::from(kind);
            assert_eq!(code.text(), kind.name());
            assert_eq!(ControllerKind::from(code), kind);
            assert_eq!(ControllerKind::from_code(code.code()), Some(kind));
        }
        assert_eq!(ControllerKind::from_code(u32::MAX), None);
    }
}
