//! The one table of what a sample holds: each field's name, how it is stored, its unit and
//! meaning, and how it is read from and written back to a [`State`]. The CSV file, the
//! `json` and the `cdr` messages (their schemas too) all iterate [`FIELDS`], so a new
//! field is one row here: it goes at the end of every format (CSV columns are only ever
//! appended, and so are the messages' fields).
//!
//! Each format keeps the order its files have had ([`Layout`]): the table is in the JSON
//! message's order; the CSV file and the CDR message list theirs once, frozen.

use armd_ipc_types::{ControllerCode, Mode, State};
use std::sync::OnceLock;

/// One sample as the files hold it: the daemon's state and `t`, the seconds since the
/// segment's first sample.
#[derive(Debug, Clone, Copy, Default)]
pub struct Sample {
    pub t: f64,
    pub state: State,
}

/// A field's value: an integer, a number, or three numbers (joints 1..3, or x, y, z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    Int(u64),
    Real(f64),
    Three([f64; 3]),
}

impl Value {
    fn int(self) -> u64 {
        match self {
            Value::Int(i) => i,
            v => panic!("{v:?} is not an integer"),
        }
    }

    fn real(self) -> f64 {
        match self {
            Value::Real(x) => x,
            v => panic!("{v:?} is not a number"),
        }
    }

    fn three(self) -> [f64; 3] {
        match self {
            Value::Three(v) => v,
            v => panic!("{v:?} is not three numbers"),
        }
    }
}

/// How a field is stored.
#[derive(Debug, Clone, Copy)]
pub enum Kind {
    U64,
    U32,
    /// A u32 code with a name: the JSON message adds the name as the field `.0`
    /// (`mode_name`), from `.1`.
    Code(&'static str, fn(u32) -> &'static str),
    F64,
    /// Joints 1, 2, 3: CSV columns `<name>1`, `<name>2`, `<name>3`.
    Joints,
    /// A point: a JSON object `{x, y, z}`, a CDR `armd_msgs/Xyz`, these CSV columns.
    Xyz([&'static str; 3]),
}

/// A field's unit, as the JSON schema states it; the CDR definition states those of
/// angles, speeds, accelerations, torques and positions once in its header, the others
/// with the field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    None,
    Rad,
    RadPerS,
    RadPerS2,
    NewtonMetre,
    Inch,
    Micros,
}

impl Unit {
    /// The JSON schema's spelling.
    pub fn json(self) -> Option<&'static str> {
        match self {
            Unit::None => None,
            Unit::Rad => Some("rad"),
            Unit::RadPerS => Some("rad/s"),
            Unit::RadPerS2 => Some("rad/s²"),
            Unit::NewtonMetre => Some("N·m"),
            Unit::Inch => Some("inches"),
            Unit::Micros => Some("µs"),
        }
    }

    /// The CDR definition's (ASCII), where the field states it.
    pub fn cdr(self) -> Option<&'static str> {
        match self {
            Unit::Micros => Some("us"),
            _ => None,
        }
    }
}

/// One field of a sample, in every format.
pub struct Field {
    pub name: &'static str,
    pub kind: Kind,
    pub unit: Unit,
    /// What it is (without its unit).
    pub doc: &'static str,
    pub get: fn(&Sample) -> Value,
    /// Writes a value read back (of the field's kind) into the sample.
    pub set: fn(&mut Sample, Value),
}

impl Field {
    /// The JSON schema's description: what it is, its unit, and for a code the codes.
    pub fn json_description(&self) -> String {
        let mut d = match self.kind {
            Kind::Code(..) => format!("{} code: {}", self.name, self.doc),
            _ => self.doc.to_string(),
        };
        if let Some(unit) = self.unit.json() {
            d = format!("{d}, {unit}");
        }
        if matches!(self.kind, Kind::Joints) {
            d.push_str(", joints 1, 2, 3");
        }
        d
    }

    /// The CDR definition's comment.
    pub fn cdr_comment(&self) -> String {
        match self.unit.cdr() {
            Some(unit) => format!("{}, {unit}", self.doc),
            None => self.doc.to_string(),
        }
    }

    /// The CSV columns the field fills.
    pub fn csv_columns(&self) -> Vec<String> {
        match self.kind {
            Kind::Joints => (1..=3).map(|j| format!("{}{j}", self.name)).collect(),
            Kind::Xyz(columns) => columns.iter().map(|c| c.to_string()).collect(),
            _ => vec![self.name.to_string()],
        }
    }
}

/// µs (a message's unit) → ns (the state's), as the logger has always read them back.
fn ns(us: f64) -> u64 {
    (us * 1000.0).round().max(0.0) as u64
}

fn mode_name(code: u32) -> &'static str {
    Mode::from_code(code).map_or("unknown", |m| m.text())
}

fn controller_name(code: u32) -> &'static str {
    ControllerCode::from_code(code).map_or("unknown", |c| c.text())
}

use Kind::*;
use Value::{Int, Real, Three};

/// Every field of a sample, in the JSON message's order. Codes and bits are those of
/// `ipc-types/README.md`.
pub static FIELDS: [Field; 21] = [
    Field {
        name: "seq",
        kind: U64,
        unit: Unit::None,
        doc: "cycle counter: +1 per cycle, from 0 at the daemon's start",
        get: |s| Int(s.state.seq),
        set: |s, v| s.state.seq = v.int(),
    },
    Field {
        name: "t_ns",
        kind: U64,
        unit: Unit::None,
        doc: "the cycle's deadline, ns, CLOCK_MONOTONIC (also the log time)",
        get: |s| Int(s.state.t_ns),
        set: |s, v| s.state.t_ns = v.int(),
    },
    Field {
        name: "t",
        kind: F64,
        unit: Unit::None,
        doc: "seconds since the segment's first sample",
        get: |s| Real(s.t),
        set: |s, v| s.t = v.real(),
    },
    Field {
        name: "mode",
        kind: Code("mode_name", mode_name),
        unit: Unit::None,
        doc: "0 disabled, 1 hold, 2 tracking, 3 moving, 4 faulted, 5 e-stopped",
        get: |s| Int(u64::from(s.state.mode)),
        set: |s, v| s.state.mode = v.int() as u32,
    },
    Field {
        name: "controller",
        kind: Code("controller_name", controller_name),
        unit: Unit::None,
        doc: "0 off, 1 pd, 2 pid, 3 pid-ff, 4 model-ff, 5 ctc",
        get: |s| Int(u64::from(s.state.controller)),
        set: |s, v| s.state.controller = v.int() as u32,
    },
    Field {
        name: "q",
        kind: Joints,
        unit: Unit::Rad,
        doc: "measured joint angles",
        get: |s| Three(s.state.q),
        set: |s, v| s.state.q = v.three(),
    },
    Field {
        name: "qd",
        kind: Joints,
        unit: Unit::RadPerS,
        doc: "estimated joint speeds",
        get: |s| Three(s.state.qd),
        set: |s, v| s.state.qd = v.three(),
    },
    Field {
        name: "q_des",
        kind: Joints,
        unit: Unit::Rad,
        doc: "desired joint angles",
        get: |s| Three(s.state.q_des),
        set: |s, v| s.state.q_des = v.three(),
    },
    Field {
        name: "qd_des",
        kind: Joints,
        unit: Unit::RadPerS,
        doc: "desired joint speeds",
        get: |s| Three(s.state.qd_des),
        set: |s, v| s.state.qd_des = v.three(),
    },
    Field {
        name: "qdd_des",
        kind: Joints,
        unit: Unit::RadPerS2,
        doc: "desired joint accelerations",
        get: |s| Three(s.state.qdd_des),
        set: |s, v| s.state.qdd_des = v.three(),
    },
    Field {
        name: "tau",
        kind: Joints,
        unit: Unit::NewtonMetre,
        doc: "commanded torques after saturation",
        get: |s| Three(s.state.tau),
        set: |s, v| s.state.tau = v.three(),
    },
    Field {
        name: "tip",
        kind: Xyz(["x", "y", "z"]),
        unit: Unit::Inch,
        doc: "tip position FK(q)",
        get: |s| Three(s.state.tip_in),
        set: |s, v| s.state.tip_in = v.three(),
    },
    Field {
        name: "tip_des",
        kind: Xyz(["x_des", "y_des", "z_des"]),
        unit: Unit::Inch,
        doc: "desired tip position FK(q_des)",
        get: |s| Three(s.state.tip_des_in),
        set: |s, v| s.state.tip_des_in = v.three(),
    },
    Field {
        name: "wake_latency_us",
        kind: F64,
        unit: Unit::Micros,
        doc: "how late the cycle woke after its deadline",
        get: |s| Real(s.state.wake_latency_ns as f64 / 1000.0),
        set: |s, v| s.state.wake_latency_ns = ns(v.real()),
    },
    Field {
        name: "cycle_us",
        kind: F64,
        unit: Unit::Micros,
        doc: "wall-clock time of the previous cycle (preemption included)",
        get: |s| Real(s.state.cycle_ns as f64 / 1000.0),
        set: |s, v| s.state.cycle_ns = ns(v.real()),
    },
    Field {
        name: "cycle_cpu_us",
        kind: F64,
        unit: Unit::Micros,
        doc: "CPU time of the control thread in the previous cycle",
        get: |s| Real(f64::from(s.state.cycle_cpu_ns) / 1000.0),
        set: |s, v| s.state.cycle_cpu_ns = ns(v.real()) as u32,
    },
    Field {
        name: "traj_buffered",
        kind: U32,
        unit: Unit::None,
        doc: "trajectory points waiting in the daemon's buffer",
        get: |s| Int(u64::from(s.state.traj_buffered)),
        set: |s, v| s.state.traj_buffered = v.int() as u32,
    },
    Field {
        name: "overruns",
        kind: U64,
        unit: Unit::None,
        doc: "deadlines missed since the daemon started",
        get: |s| Int(s.state.overruns),
        set: |s, v| s.state.overruns = v.int(),
    },
    Field {
        name: "setpoints_rejected",
        kind: U64,
        unit: Unit::None,
        doc: "setpoints rejected since the daemon started",
        get: |s| Int(s.state.setpoints_rejected),
        set: |s, v| s.state.setpoints_rejected = v.int(),
    },
    Field {
        name: "faults",
        kind: U32,
        unit: Unit::None,
        doc: "latched fault bits",
        get: |s| Int(u64::from(s.state.faults)),
        set: |s, v| s.state.faults = v.int() as u32,
    },
    Field {
        name: "flags",
        kind: U32,
        unit: Unit::None,
        doc: "flag bits of this cycle",
        get: |s| Int(u64::from(s.state.flags)),
        set: |s, v| s.state.flags = v.int() as u32,
    },
];

/// A format's order of the fields, as its files have had it (never changed): those named
/// in `frozen`, then any other field of [`FIELDS`] in the table's order, with each field
/// of `moves` then put right after the other one named.
pub struct Layout {
    frozen: &'static [&'static str],
    moves: &'static [(&'static str, &'static str)],
    fields: OnceLock<Vec<&'static Field>>,
}

impl Layout {
    /// These fields first, in this order.
    pub const fn frozen(frozen: &'static [&'static str]) -> Self {
        Self {
            frozen,
            moves: &[],
            fields: OnceLock::new(),
        }
    }

    /// The table's order, each `(field, after)` moved to follow `after`.
    pub const fn moved(moves: &'static [(&'static str, &'static str)]) -> Self {
        Self {
            frozen: &[],
            moves,
            fields: OnceLock::new(),
        }
    }

    /// The fields in this format's order.
    pub fn fields(&self) -> &[&'static Field] {
        self.fields.get_or_init(|| {
            let named = self.frozen.iter().map(|name| field(name));
            let rest = FIELDS.iter().filter(|f| !self.frozen.contains(&f.name));
            let mut fields: Vec<&'static Field> = named.chain(rest).collect();
            for (name, after) in self.moves {
                let moving = field(name);
                fields.retain(|f| f.name != moving.name);
                let at = fields.iter().position(|f| f.name == *after);
                let at = at.unwrap_or_else(|| panic!("`{after}` is no field"));
                fields.insert(at + 1, moving);
            }
            fields
        })
    }
}

/// The field of this name.
fn field(name: &str) -> &'static Field {
    FIELDS
        .iter()
        .find(|f| f.name == name)
        .unwrap_or_else(|| panic!("`{name}` is no field"))
}

/// The table's own order: the JSON message's.
pub static TABLE_ORDER: Layout = Layout::frozen(&[]);

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A sample in which every field of the table holds a value of its own (exactly
    /// representable in every format), for the formats' tests.
    pub(crate) fn distinct_sample() -> Sample {
        let mut s = Sample::default();
        for (i, f) in FIELDS.iter().enumerate() {
            let i = i as f64;
            let v = match f.kind {
                U64 | U32 | Code(..) => Int(100 + i as u64),
                F64 => Real(0.5 + i),
                Joints | Xyz(_) => Three([i + 0.25, i + 0.5, -i - 0.75]),
            };
            (f.set)(&mut s, v);
            assert_eq!((f.get)(&s), v, "{} reads back what was set", f.name);
        }
        s
    }

    /// Each field's value in `got` is the one [`distinct_sample`] gave it.
    pub(crate) fn assert_every_field(got: &Sample, format: &str) {
        let want = distinct_sample();
        for f in &FIELDS {
            assert_eq!((f.get)(got), (f.get)(&want), "{format} carries {}", f.name);
        }
    }

    #[test]
    fn the_names_are_unique_and_each_layout_holds_every_field_once() {
        let mut names: Vec<&str> = FIELDS.iter().map(|f| f.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), FIELDS.len());
        for layout in [
            &TABLE_ORDER,
            &crate::csv::LAYOUT,
            &crate::format::cdr::LAYOUT,
        ] {
            let mut got: Vec<&str> = layout.fields().iter().map(|f| f.name).collect();
            got.sort_unstable();
            assert_eq!(got, names);
        }
    }
}
