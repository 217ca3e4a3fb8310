//! Waypoint files: CSV rows `t,q1,q2,q3` (rad) or `t,x,y,z` (inches), and the smooth
//! interpolation through them.

use armd_core::traj::{Order, PolySegments, Setpoint, TrajError, Waypoint};
use armd_core::Joints;

/// What the three value columns hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Columns {
    /// `t,q1,q2,q3`: joint angles, rad.
    Joints,
    /// `t,x,y,z`: the tip's position, inches.
    Cartesian,
}

/// Parsed rows: times shifted so that the first row is at t = 0, strictly increasing.
#[derive(Debug, Clone, PartialEq)]
pub struct Rows {
    /// What the values are.
    pub columns: Columns,
    /// Times, s, from 0.
    pub t: Vec<f64>,
    /// The three values of each row.
    pub values: Vec<[f64; 3]>,
}

/// What is wrong with a waypoint file; `line` is 1-based.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParseError {
    /// `--cartesian` given for a file whose header names joint angles.
    #[error("line {line}: --cartesian, but the header `{header}` names joint angles (t,q1,q2,q3)")]
    CartesianFlagOnJoints {
        /// The header's line.
        line: usize,
        /// The header as written.
        header: String,
    },
    /// A first line that is neither numbers nor a known header.
    #[error(
        "line {line}: the header must be `t,q1,q2,q3` (rad) or `t,x,y,z` (in), not `{header}`"
    )]
    Header {
        /// The header's line.
        line: usize,
        /// The header as written.
        header: String,
    },
    /// A row without exactly four fields.
    #[error(
        "line {line}: expected 4 comma-separated numbers (t and three values), found {found} \
         field{}",
        plural(*.found)
    )]
    Fields {
        /// The row's line.
        line: usize,
        /// How many fields it has.
        found: usize,
    },
    /// A field that is a number but not a finite one.
    #[error("line {line}: `{field}` is not finite")]
    NotFinite {
        /// The row's line.
        line: usize,
        /// The field as written.
        field: String,
    },
    /// A field that is not a number.
    #[error("line {line}: `{field}` is not a number")]
    NotANumber {
        /// The row's line.
        line: usize,
        /// The field as written.
        field: String,
        /// Why it does not parse.
        #[source]
        source: std::num::ParseFloatError,
    },
    /// A row whose time is not after the previous row's.
    #[error(
        "line {line}: t = {t} s is not after the previous row's t = {previous} s (times must \
         increase)"
    )]
    NotIncreasing {
        /// The row's line.
        line: usize,
        /// Its time, s.
        t: f64,
        /// The previous row's time, s.
        previous: f64,
    },
    /// Fewer than two rows.
    #[error("{rows} waypoint row{}: at least two are needed", plural(*.rows))]
    TooFewRows {
        /// How many rows there are.
        rows: usize,
    },
}

/// "s" unless `n` is 1.
fn plural(n: usize) -> &'static str {
    if n == 1 {
        ""
    } else {
        "s"
    }
}

const JOINT_HEADER: [&str; 4] = ["t", "q1", "q2", "q3"];
const CARTESIAN_HEADER: [&str; 4] = ["t", "x", "y", "z"];

/// Parses a waypoint CSV. Errors name the line (1-based) and what is wrong with it.
pub fn parse(text: &str, cartesian_flag: bool) -> Result<Rows, ParseError> {
    let mut columns = None;
    let mut t: Vec<f64> = Vec::new();
    let mut values = Vec::new();
    let mut first_line = None;
    for (i, raw) in text.lines().enumerate() {
        let n = i + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let is_first = first_line.is_none();
        first_line.get_or_insert(n);
        if is_first && fields.iter().any(|f| f.parse::<f64>().is_err()) {
            let lower: Vec<String> = fields.iter().map(|f| f.to_lowercase()).collect();
            let header: Vec<&str> = lower.iter().map(String::as_str).collect();
            columns = Some(if header == JOINT_HEADER {
                if cartesian_flag {
                    return Err(ParseError::CartesianFlagOnJoints {
                        line: n,
                        header: line.to_string(),
                    });
                }
                Columns::Joints
            } else if header == CARTESIAN_HEADER {
                Columns::Cartesian
            } else {
                return Err(ParseError::Header {
                    line: n,
                    header: line.to_string(),
                });
            });
            continue;
        }
        if fields.len() != 4 {
            return Err(ParseError::Fields {
                line: n,
                found: fields.len(),
            });
        }
        let mut row = [0.0; 4];
        for (v, f) in row.iter_mut().zip(&fields) {
            let field = || f.to_string();
            *v = match f.parse::<f64>() {
                Ok(v) if v.is_finite() => v,
                Ok(_) => {
                    return Err(ParseError::NotFinite {
                        line: n,
                        field: field(),
                    })
                }
                Err(source) => {
                    return Err(ParseError::NotANumber {
                        line: n,
                        field: field(),
                        source,
                    })
                }
            };
        }
        if let Some(&prev) = t.last() {
            if row[0] <= prev {
                return Err(ParseError::NotIncreasing {
                    line: n,
                    t: row[0],
                    previous: prev,
                });
            }
        }
        t.push(row[0]);
        values.push([row[1], row[2], row[3]]);
    }
    if t.len() < 2 {
        return Err(ParseError::TooFewRows { rows: t.len() });
    }
    let t0 = t[0];
    for v in &mut t {
        *v -= t0;
    }
    let columns = columns.unwrap_or(if cartesian_flag {
        Columns::Cartesian
    } else {
        Columns::Joints
    });
    Ok(Rows { columns, t, values })
}

/// A quintic through `points` at times `t`: at rest at both ends; inside, the velocity is the
/// central (Catmull-Rom) difference of the neighbours and the acceleration their second
/// divided difference, so position, velocity and acceleration are continuous. The three
/// coordinates may be joint angles or Cartesian positions alike.
pub fn spline(t: &[f64], points: &[[f64; 3]]) -> Result<PolySegments, TrajError> {
    let p: Vec<Joints> = points.iter().map(|v| Joints::from(*v)).collect();
    let n = p.len();
    let waypoints: Vec<Waypoint> = (0..n)
        .map(|i| {
            let state = if i == 0 || i + 1 == n {
                Setpoint::rest(p[i])
            } else {
                let (h0, h1) = (t[i] - t[i - 1], t[i + 1] - t[i]);
                let (s0, s1) = ((p[i] - p[i - 1]) / h0, (p[i + 1] - p[i]) / h1);
                Setpoint {
                    q: p[i],
                    qd: (p[i + 1] - p[i - 1]) / (h0 + h1),
                    qdd: (s1 - s0) * (2.0 / (h0 + h1)),
                }
            };
            Waypoint { t_s: t[i], state }
        })
        .collect();
    PolySegments::through(Order::Quintic, &waypoints)
}

#[cfg(test)]
mod tests {
    use super::*;
    use armd_core::traj::Trajectory;

    #[test]
    fn headers_decide_the_columns_and_times_start_at_zero() {
        let r = parse("t,q1,q2,q3\n1,0,3.14,1.57\n2,0.1,3,1.5\n", false).unwrap();
        assert_eq!(r.columns, Columns::Joints);
        assert_eq!(r.t, [0.0, 1.0]);
        let r = parse("# tip\n T, X, Y, Z \n0,10,0,12\n\n3,12,0,8\n", false).unwrap();
        assert_eq!(r.columns, Columns::Cartesian);
        assert_eq!(r.values[1], [12.0, 0.0, 8.0]);
        let r = parse("0,10,0,12\n3,12,0,8\n", true).unwrap();
        assert_eq!(r.columns, Columns::Cartesian);
    }

    #[test]
    fn bad_files_name_the_line() {
        let e = |text, flag| parse(text, flag).unwrap_err().to_string();
        assert!(e("t,a,b,c\n0,1,2,3\n", false).starts_with("line 1: the header"));
        assert!(e("t,q1,q2,q3\n0,1,2,3\n1,1,2\n", false).starts_with("line 3: expected 4"));
        assert!(e("t,q1,q2,q3\n0,1,2,3\n1,1,x,3\n", false).contains("line 3: `x` is not a number"));
        assert!(e("0,1,2,3\n\n0,1,2,3\n", false).starts_with("line 3: t = 0 s is not after"));
        assert!(e("0,1,2,inf\n1,1,2,3\n", false).starts_with("line 1: `inf` is not finite"));
        assert!(e("t,q1,q2,q3\n0,1,2,3\n", false).contains("at least two"));
        assert!(e("t,q1,q2,q3\n0,1,2,3\n1,1,2,3\n", true).contains("--cartesian"));
        assert!(e("0,1,2,3\n1,1,2\n2,1,2,3\n", false).ends_with("found 3 fields"));
        assert_eq!(
            e("0,1,2,3\n", false),
            "1 waypoint row: at least two are needed"
        );
    }

    #[test]
    fn a_field_that_is_not_a_number_keeps_the_parse_error() {
        use std::error::Error;
        let e = parse("0,1,2,3\n1,1,x,3\n", false).unwrap_err();
        assert!(matches!(e, ParseError::NotANumber { line: 2, .. }), "{e:?}");
        let source = e.source().expect("the float's parse error");
        assert_eq!(
            source.to_string(),
            "x".parse::<f64>().unwrap_err().to_string()
        );
    }

    #[test]
    fn the_spline_passes_through_the_waypoints_smoothly() {
        let t = [0.0, 1.0, 2.5, 3.0];
        let p = [
            [0.0, 1.0, 2.0],
            [0.5, 1.5, 1.0],
            [0.2, 2.0, 0.0],
            [0.0, 1.0, 0.5],
        ];
        let s = spline(&t, &p).unwrap();
        for (ti, pi) in t.iter().zip(&p) {
            assert!((s.sample(*ti).unwrap().q - Joints::from(*pi)).norm() < 1e-12);
        }
        let (a, b) = (s.sample(0.0).unwrap(), s.sample(3.0).unwrap());
        assert!(a.qd.norm() < 1e-12 && b.qd.norm() < 1e-12);
        // Continuous at the inner knots, velocity the central difference.
        for &k in &t[1..3] {
            let (l, r) = (s.sample(k - 1e-9).unwrap(), s.sample(k + 1e-9).unwrap());
            assert!((l.qd - r.qd).norm() < 1e-6 && (l.qdd - r.qdd).norm() < 1e-5);
        }
        let want = (Joints::from(p[2]) - Joints::from(p[0])) / 2.5;
        assert!((s.sample(1.0).unwrap().qd - want).norm() < 1e-12);
    }
}
